"""``drake-jump explore``: a live explorer of the squat jump in the browser."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "explore",
        help="serve a local web page to explore the jump live (controls, plots, re-optimise)",
        description="Serve the explorer: a web page where the muscles' F_max, l_CE,opt, SE "
        "compliance and switch times, the parameter set, start posture and STIM rise rate "
        "are controls, and the jump, its STIM, active state, CE force and work follow every "
        "change; re-optimise the control, pin a state and compare, export a study or "
        "result file. Binds to 127.0.0.1 unless --host says otherwise; Ctrl-C stops it. "
        "docs/explorer.md.",
    )
    p.add_argument(
        "--model",
        default="revised",
        metavar="NAME|FILE",
        help="parameter set: revised (default), original, or a YAML file in the same schema",
    )
    p.add_argument("--port", type=int, default=8050, metavar="N", help="port (default 8050)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1: this machine only)",
    )
    p.add_argument(
        "--meshcat",
        action="store_true",
        help="also show the 3-D view of the jump (Drake's Meshcat, on a port of its own)",
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from drake_jump.explorer.app import Server, check_port, create_app, warm_up
    from drake_jump.explorer.engine import ExploreState, JumpEngine
    from drake_jump.model.params import load_parameters

    check_port(args.host, args.port)  # before seconds of warm-up
    load_parameters(args.model)  # a bad --model is one line
    engine = JumpEngine(extra_sets=[args.model])
    state = ExploreState(parameter_set=args.model)
    print("drake-jump explore: preparing the model…", file=sys.stderr, flush=True)
    warm_up(engine, state)
    viewer = None
    if args.meshcat:
        from drake_jump.explorer.meshcat_view import MeshcatView

        viewer = MeshcatView(engine, state)
    app = create_app(
        args.model,
        engine,
        meshcat_url=None if viewer is None else viewer.url,
        meshcat_view=viewer,
    )
    server = Server(app, args.host, args.port)
    server.meshcat = viewer  # closed with the server
    try:
        where = (
            "this machine only" if args.host in ("127.0.0.1", "localhost", "::1") else "the network"
        )
        print(
            f"drake-jump explore: serving {server.url} (bound to {args.host}: {where}); "
            "Ctrl-C stops it",
            flush=True,
        )
        server.serve_forever()  # Werkzeug's server returns on Ctrl-C
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    print("drake-jump explore: stopped", file=sys.stderr)
    return 0
