"""``crawler-ros``: offline tools for the crawler (simulate, ...)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..model import ModelError
from . import bagtools, demo, plot, simulate


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command."""
    parser = argparse.ArgumentParser(prog="crawler-ros", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    simulate.add_parser(sub)
    bagtools.add_parsers(sub)
    plot.add_parser(sub)
    demo.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one sub-command; bad input exits 2 with a one-line reason, never a traceback."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ModelError as e:
        where = getattr(args, "schedule", None) or getattr(args, "run", None)
        print(f"crawler-ros: error: {where}: {e}" if where else f"crawler-ros: error: {e}",
              file=sys.stderr)
        return 2
    except OSError as e:
        print(f"crawler-ros: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 2
    except ValueError as e:  # e.g. a file that is not a bag
        print(f"crawler-ros: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
