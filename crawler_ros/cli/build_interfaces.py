"""``crawler-ros build-interfaces``: standard interface packages PyPI lacks, for the pip path."""

from __future__ import annotations

import argparse
import os
import sys
import textwrap

from ..interfaces import PACKAGES


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the ``build-interfaces`` sub-command."""
    names = ", ".join(PACKAGES)
    p = sub.add_parser(
        "build-interfaces", help=f"build {names} into this venv (pip path)",
        description=textwrap.fill(
            f"Build {names} (the parts crawler_ros uses, with upstream's names and fields, so "
            "upstream's type hashes) with the rosidl generators of the ROS wheels, and install "
            "them into the active virtual environment. A second run with nothing changed does "
            "nothing. Needs cmake, a C and C++ compiler, make, and pip install "
            "'crawler_ros[ros,interfaces]'. A ROS install has these packages from its "
            "distribution: nothing to build there.", 88),
        epilog="examples:\n"
               "  crawler-ros build-interfaces\n"
               "  AMENT_PREFIX_PATH=$VIRTUAL_ENV python -c 'import control_msgs.action'",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", "-j", type=int, default=min(2, os.cpu_count() or 1), metavar="N",
                   help="parallel compile jobs (default: 2, or 1 on one core)")
    p.add_argument("--force", action="store_true",
                   help="rebuild even if up to date, and replace files in the way")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``crawler-ros build-interfaces``."""
    from ..interfaces.build import BuildError, MissingError, build_interfaces
    from .main import PROG, error

    def say(line: str) -> None:
        print(f"build-interfaces: {line}", file=sys.stderr, flush=True)

    try:
        outcome = build_interfaces(jobs=args.jobs, force=args.force, say=say)
    except MissingError as e:  # as a missing extra is said: crawler-ros X needs Y: command
        print(f"{PROG} build-interfaces {e}", file=sys.stderr)
        return 2
    except BuildError as e:
        print(error("build-interfaces", e), file=sys.stderr)
        return 2
    names = ", ".join(PACKAGES)
    if not outcome.built:
        say(f"{names} are up to date in {outcome.prefix} (built "
            f"{outcome.stamp.get('built_at', '?')}; --force rebuilds)")
        return 0
    total = sum(sum(s.values()) for s in outcome.seconds.values())
    say(f"installed {names} into {outcome.prefix} ({outcome.size_bytes / 1e6:.1f} MB, "
        f"{total:.0f} s); rclpy finds them with AMENT_PREFIX_PATH={outcome.prefix}")
    return 0
