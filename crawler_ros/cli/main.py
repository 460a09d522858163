"""``crawler-ros``: the command line of crawler_ros (simulate, demo, bag tools, sweeps).

Every sub-command fails the same way: one line on stderr, ``crawler-ros: error: ...``, exit
status 2, never a traceback. A sub-command that needs an optional extra it lacks says which,
in one line, before it starts anything. SIGINT, SIGTERM and SIGHUP stop every sub-command
alike (``crawler_ros.stopping``): one line, its files finished or named as partial, exit
status 128 + the signal's number (130, 143, 129).

This module imports little at its top, so that the stop signals are handled from the first
moment of a run (a heavy import is still going on when a service manager may send SIGTERM).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import stat
import sys
import textwrap
from collections.abc import Callable, Sequence

from .. import __version__, requirements, stopping
from ..oneline import line

PROG = "crawler-ros"

DESCRIPTION = """\
An exact simulator of the bio-inspired N-segment crawler of Gidoni and DeSimone, with
ROS 2 nodes and tools for the MCAP bags they record. The commands below work without ROS,
except demo (it runs the nodes).
"""

EPILOG = """\
examples:
  crawler-ros demo                                   simulator + gait + recorder, bag and plot
  crawler-ros simulate config/demo_schedule.yaml     a schedule through the exact solver
  crawler-ros info runs/demo_20261214-101500         what a recorded bag holds
  crawler-ros plot runs/demo_20261214-101500 -o run.png

crawler-ros COMMAND --help shows the options of each command.
"""

#: Optional extras of setup.py: what each brings (for the message) and the modules it provides.
EXTRAS: dict[str, tuple[str, tuple[str, ...]]] = {
    name: (what, modules) for name, (what, _pip, modules) in requirements.EXTRAS.items()}

#: The extras a sub-command needs before it starts (checked up front: nothing half-done).
NEEDS: dict[str, tuple[str, ...]] = {"demo": ("ros", "plot"), "plot": ("plot",),
                                     "sweep": ("sweep",), "view": ("view",)}

#: Runtime dependencies (install_requires) by module: a ROS install takes them from pip.
RUNTIME: dict[str, str] = requirements.RUNTIME

#: The sub-command modules of crawler_ros.cli and the commands each registers, in help order.
COMMANDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("demo", ("demo",)), ("simulate", ("simulate",)),
    ("bagtools", ("info", "resim", "export", "repair")), ("plot", ("plot",)),
    ("view", ("view",)), ("sweep", ("sweep",)), ("build_interfaces", ("build-interfaces",)))

#: Help for sub-commands whose own parser lacks it: (description, epilog with examples).
HELP: dict[str, tuple[str, str]] = {
    "simulate": (
        "Run a schedule file (YAML, or JSON by suffix) through the exact solver, offline:\n"
        "no time step, every slip event located exactly. Prints a summary, or one JSON\n"
        "object with --json; --trace writes the state after every stretch of constant motion.",
        "examples:\n"
        "  crawler-ros simulate config/demo_schedule.yaml\n"
        "  crawler-ros simulate run.yaml --json | python -m json.tool\n"
        "  crawler-ros simulate run.yaml --trace run.csv\n\n"
        "The file format is in the README (section crawler-ros simulate)."),
}


class MissingExtraError(Exception):
    """A sub-command needs an optional extra that is not installed."""


def missing_extras(*extras: str) -> list[str]:
    """The extras among ``extras`` some of whose modules cannot be found (nothing imported)."""
    return [x for x in extras
            if any(importlib.util.find_spec(m) is None for m in EXTRAS[x][1])]


def require(command: str, *extras: str) -> None:
    """Raise ``MissingExtraError`` with the one line to show if ``command`` lacks an extra."""
    missing = missing_extras(*extras)
    if missing:
        what = " and ".join(EXTRAS[x][0] for x in missing)
        raise MissingExtraError(f"{PROG} {command} needs {what}: "
                                f"pip install 'crawler_ros[{','.join(missing)}]'")


def _extra_of(module: str | None) -> str | None:
    top = (module or "").split(".")[0]
    return next((x for x, (_w, mods) in EXTRAS.items() if top in mods), None)


def _register(sub: argparse._SubParsersAction[argparse.ArgumentParser], module: str,
              commands: tuple[str, ...]) -> None:
    """Register a sub-command module's commands; if the module cannot import a dependency
    (an extra, or a runtime package a ROS install lacks), stand-ins that take any arguments,
    ``--help`` too, and say in one line what to install."""
    try:
        mod = importlib.import_module(f"{__package__}.{module}")
    except ModuleNotFoundError as e:
        if e.name == f"{__package__}.{module}":
            return  # not part of this build
        top = (e.name or "").split(".")[0]
        if _extra_of(top) is None and top not in RUNTIME:
            raise
        missing = e
        for name in commands:
            p = sub.add_parser(name, help=f"(unavailable: needs {top})", add_help=False,
                               prefix_chars="\0")
            p.add_argument("rest", nargs="*", help=argparse.SUPPRESS)

            def say(args: argparse.Namespace) -> int:
                print(_missing_module(args.command, missing), file=sys.stderr)
                return 2

            p.set_defaults(func=say)
        return
    (getattr(mod, "add_parsers", None) or mod.add_parser)(sub)  # bagtools has several


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command."""
    parser = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module, commands in COMMANDS:
        _register(sub, module, commands)
    for name, p in sub.choices.items():  # fill in the help a sub-command's parser lacks
        description, epilog = HELP.get(name, ("", ""))
        if p.formatter_class is argparse.HelpFormatter and (description or epilog):
            # raw, for the examples' line breaks; a description of its own is wrapped here
            p.formatter_class = argparse.RawDescriptionHelpFormatter
            if p.description:
                p.description = textwrap.fill(" ".join(p.description.split()), 88)
        p.description = p.description or description
        p.epilog = p.epilog or epilog
    return parser


def error(*parts: object) -> str:
    """``crawler-ros: error: a: b: c``, leaving out empty parts (never ``error: : x``); each
    part one bounded line (a 900 kB argument is not quoted whole)."""
    return f"{PROG}: error: " + ": ".join(line(str(p)) for p in parts if p not in (None, ""))


def _os_error(e: OSError) -> str:
    if e.strerror:
        return error(e.filename, e.filename2, e.strerror)
    return error(e)


def _stdout_is_a_pipe() -> bool:
    try:
        return stat.S_ISFIFO(os.fstat(sys.stdout.fileno()).st_mode)
    except (OSError, ValueError, AttributeError):
        return False


def _quiet_stdout() -> None:
    """The reader went away (``| head``): send the rest to /dev/null, as Unix tools do."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def _missing_module(command: str, e: ModuleNotFoundError) -> str:
    """The one line for a module that could not be imported: what to install."""
    who = f"{PROG} {command}" if command else PROG
    top = (e.name or "").split(".")[0]
    extra = _extra_of(top)
    if extra is not None:
        return f"{who} needs {EXTRAS[extra][0]}: pip install 'crawler_ros[{extra}]'"
    if top in RUNTIME:
        name = requirements.project(RUNTIME[top])
        return f"{who} needs the Python package {name}: pip install {name}"
    return error(f"missing Python module {e.name!r} (reinstall crawler_ros)")


def _run(func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a sub-command; its errors become one line and exit 2."""
    from ..model import ModelError

    where = getattr(args, "schedule", None) or getattr(args, "run", None)
    try:
        require(args.command, *NEEDS.get(args.command, ()))
        return int(func(args))
    except MissingExtraError as e:
        print(e, file=sys.stderr)
    except ModuleNotFoundError as e:  # an import deep inside a command
        print(_missing_module(args.command, e), file=sys.stderr)
    except ModelError as e:
        print(error(where, e.field, e.reason), file=sys.stderr)
    except BrokenPipeError:
        raise  # main's: the reader of stdout went away
    except OSError as e:
        print(_os_error(e), file=sys.stderr)
    except ValueError as e:  # e.g. a file that is not a bag
        print(error(where if where is not None and str(where) not in str(e) else None, e),
              file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run one sub-command; bad input exits 2 with a one-line reason, never a traceback; a
    stop signal exits 128 + its number with one line."""
    with stopping.installed():
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    command = ""
    try:
        args = build_parser().parse_args(argv)
        command = args.command
        code = _run(args.func, args)
        sys.stdout.flush()  # a closed pipe shows here at the latest, inside the handler
        return code
    except BrokenPipeError:
        if not _stdout_is_a_pipe():
            print(error("broken pipe"), file=sys.stderr)
            return 2
        _quiet_stdout()  # `crawler-ros simulate ... | head`: exit quietly, as Unix tools do
        return 128 + 13  # the status of a writer killed by SIGPIPE
    except ModuleNotFoundError as e:  # a sub-command module that imports an extra
        print(_missing_module(command, e), file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:  # a stop signal the sub-command left to us
        signum = stopping.signal_of(e)
        print(f"{PROG}: interrupted ({stopping.signal_name(signum)})", file=sys.stderr)
        return stopping.exit_status(signum)
    except Exception as e:  # a bug: still one line; the traceback on request
        if os.environ.get("CRAWLER_ROS_DEBUG"):
            raise
        print(f"{PROG}: internal error: {type(e).__name__}: {line(str(e))} "
              "(CRAWLER_ROS_DEBUG=1 shows the traceback; please report it)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
