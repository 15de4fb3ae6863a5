"""``h2r-bench edit-api``: tools for the video-editing API adapter (``--model edit-api``).

``mock`` serves the edit-api job protocol on 127.0.0.1 with a deterministic edit (the reference
image pasted through the mask) and seeded faults, for tests and for trying the adapter:

    $ h2r-bench edit-api mock --port 8765 &
    $ h2r-bench run --model edit-api --mode hi2r --model-arg endpoint=http://127.0.0.1:8765
    $ h2r-bench edit-api mock --port 8765 --fail-rate 0.3 --malformed-rate 0.2 --latency 1.5 --seed 7
    $ h2r-bench run --model edit-api-masked --mode hi2r --batch-size 4 --model-arg concurrency=4

When $H2R_EDIT_API_KEY is set, the mock requires it as a bearer token on job calls.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("edit-api", help="video-editing API adapter tools (a local mock server)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    p = actions.add_parser("mock", help="serve the edit-api protocol on 127.0.0.1 (deterministic edit, seeded faults)")
    p.add_argument("--port", type=int, default=8765, help="TCP port on 127.0.0.1 (default 8765; 0 picks a free one)")
    p.add_argument("--fail-rate", type=float, default=0.0, help="fraction of requests answered 429/503 (default 0)")
    p.add_argument("--malformed-rate", type=float, default=0.0,
                   help="fraction of results that are not a video or of the wrong size (default 0)")
    p.add_argument("--latency", type=float, default=0.0, help="seconds a job takes (queued, then running; default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault draws (default 0)")
    p.add_argument("--profile", default="default", help="provider profile to speak (default: the documented protocol)")
    p.set_defaults(func=run_mock)


def _rate(name: str, value: float) -> float:
    from h2r_bench.errors import H2RError

    if not 0.0 <= value <= 1.0:
        raise H2RError(f"--{name} must be in [0, 1], got {value}")
    return value


def run_mock(args: argparse.Namespace) -> int:
    import os

    from h2r_bench.baselines.edit_api.adapter import KEY_ENV
    from h2r_bench.baselines.edit_api.mock import MockConfig, MockServer
    from h2r_bench.errors import H2RError

    if args.latency < 0:
        raise H2RError(f"--latency must be >= 0, got {args.latency}")
    config = MockConfig(fail_rate=_rate("fail-rate", args.fail_rate),
                        malformed_rate=_rate("malformed-rate", args.malformed_rate),
                        latency=args.latency, seed=args.seed, profile=args.profile, key=os.environ.get(KEY_ENV) or None)
    try:
        server = MockServer(config, port=args.port)
    except OSError as err:
        raise H2RError(f"--port {args.port}: cannot listen on 127.0.0.1 ({err.strerror})") from None
    auth = f"requires the bearer token in ${KEY_ENV}" if config.key else "no auth"
    print(f"edit-api mock on {server.url} (profile {config.profile}, {auth}); Ctrl-C stops it", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0
