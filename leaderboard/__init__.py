"""The leaderboard folder, installed as ``h2r_bench.leaderboard_files``: the submission schema and the
registered split manifests (with reference I3D features) that ``h2r-bench leaderboard validate`` reads."""
