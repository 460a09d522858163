"""``crawler-ros view RUN``: a recorded run in Rerun's web viewer, offline, on 127.0.0.1.

The bag is read with the project's reader and logged through ``crawler_ros.view.entities``
into Rerun's gRPC proxy, which a child ``rerun`` process serves with the web viewer; or,
with ``--save``, into a Rerun recording file. Needs the view extra (rerun-sdk).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..view.recording import Recorded

DEFAULT_PORT = 9090  # Rerun's own web viewer port


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``view``."""
    p = sub.add_parser(
        "view", help="show a run in the browser (Rerun's web viewer, offline, 127.0.0.1)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Serve a recorded run and Rerun's web viewer on 127.0.0.1 and print the\n"
                    "address to open in a browser: leg positions, eps and tension against\n"
                    "simulated time, each leg's slip and the slip events on a timeline, the\n"
                    "crawler in 3D with its legs coloured by slip, and for N = 2 the tension\n"
                    "moving in the stasis domain K. Rerun's time slider seeks, pauses, plays\n"
                    "and sets the speed. Nothing leaves this machine: Rerun's analytics are\n"
                    "off and the page may connect to nothing else. Ctrl-C stops it. With\n"
                    "--save, write a Rerun recording instead (open it with `rerun FILE.rrd`).\n"
                    "Needs rerun-sdk (the view extra).",
        epilog="examples:\n  crawler-ros view runs/demo_20261214-101500\n"
               "  crawler-ros view runs/demo_20261214-101500 --port 9191\n"
               "  crawler-ros view runs/two_crawlers --namespace /robot1\n"
               "  crawler-ros view runs/demo_20261214-101500 --save demo.rrd\n\n"
               "A live run: crawler-ros demo --view.")
    p.add_argument("run", type=Path, help="bag directory or .mcap file")
    p.add_argument("--namespace", default=None,
                   help="crawler namespace, e.g. /robot1 (default: the bag's only crawler)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"the viewer's port on 127.0.0.1 (default {DEFAULT_PORT}; 0: any "
                        "free port)")
    p.add_argument("--save", type=Path, default=None, metavar="FILE.rrd",
                   help="write a Rerun recording (with its layout) instead of serving")
    p.add_argument("--force", action="store_true", help="--save: replace an existing FILE")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros view``."""
    from ..model import ModelError
    from ..view.server import quiet_sdk

    if not 0 <= args.port <= 65535:
        raise ModelError("--port", f"must be 0 to 65535, got {args.port}")
    quiet_sdk()  # before the SDK is imported
    from ..view import recording

    if args.save is not None:
        recording.check_output(args.save, args.force)  # before the bag is read
    recorded = recording.read_bag(args.run, args.namespace)
    rid = recording.recording_id(args.run, recorded.run.namespace)
    what = (f"{len(recorded.run.legs)} states of the crawler {recorded.run.namespace or '/'}, "
            f"{len(recorded.events)} events")
    if args.save is not None:
        recording.write_rrd(recorded, args.save, rid, args.force)
        print(f"wrote {args.save} ({what}); open it with: rerun {args.save}")
        return 0
    return serve(recorded, rid, args.port, what)


def serve(recorded: Recorded, rid: str, port: int, what: str) -> int:
    """Stream ``recorded`` into a new viewer on ``port``; serve it until Ctrl-C/SIGTERM."""
    from ..view import recording
    from ..view.entities import blueprint
    from ..view.server import ViewerServer, serve_until_stopped

    server = ViewerServer(port)  # a port in use: ViewerError, one line and exit 2
    try:
        rec = recording.new_stream(rid)
        rec.connect_grpc(server.grpc_url, default_blueprint=blueprint(recorded.params))
        recording.log_recorded(rec, recorded)
        rec.flush()
        rec.disconnect()  # the proxy keeps it for every browser that opens the page
        print(f"viewer: {server.url}", flush=True)
        print(f"crawler-ros view: serving {what}; open the address above in a browser "
              "(Ctrl-C stops)", file=sys.stderr, flush=True)
        why = serve_until_stopped(server)
    finally:
        server.close()
    print(f"crawler-ros view: {why}", file=sys.stderr)
    return 0 if why == "stopped" else 1
