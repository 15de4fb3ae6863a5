"""Video-to-policy: read a robot video's gripper trajectory and execute it in ``H2R-Kitchen-v0``.

* ``net``        ``PoseNet``, a small CNN: one robot frame -> grip-site pose and finger opening
* ``estimator``  ``PoseEstimator``: shipped weights, a video -> ``Trajectory`` -> the env's actions
* ``train``      trains ``PoseNet`` on a sim split's renders and ground-truth ``eef_pose`` / ``gripper``
* ``execute``    runs a predictions folder through the env: per-clip success, tracking error, ``exec_sr``

Importing this package is cheap; torch, MuJoCo and Gymnasium load inside the functions that need them.
"""
