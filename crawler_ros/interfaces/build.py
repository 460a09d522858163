"""Build the interface packages of ``definitions/`` and install them into a venv (no ROS import).

For each package, three subprocesses with a timeout each, their output in the package's log:
``cmake`` configures in a temporary build directory (never in the source tree), builds, and
installs with ``DESTDIR`` into a staging directory inside the prefix. Then the staged files are
moved into the prefix (renames on one file system): a package's libraries and share/ first,
its Python package next, its ament index markers last, so an interrupted run never leaves an
importable half; a stamp in the prefix says what is ours and whether it is complete. The stamp
holds a digest of the definitions, of this module, of the tools and of the ROS wheels: a run
with the same digest does nothing.

The ROS wheels of PyPI need three fix-ups for such a build (measured): the build wheels they
do not declare come with the ``interfaces`` extra of setup.py; ``AMENT_PREFIX_PATH`` names the
prefix at configure time (else "No 'rosidl_typesupport_c' found"); and the Python and numpy
include directories of the machine that built the wheels, named in their exported targets, are
replaced by this machine's at configure time (``cmake/wheel_fixups.cmake``), the venv untouched.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import sysconfig
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..requirements import EXTRAS
from . import PACKAGES

HERE = Path(__file__).resolve().parent
DEFINITIONS = HERE / "definitions"
FIXUPS = HERE / "cmake" / "wheel_fixups.cmake"
#: The CMake shared by the packages' CMakeLists.txt (interface_package.cmake).
CMAKE = HERE / "cmake"

#: In the prefix: what build-interfaces installed there, and the lock of a running build.
STAMP_NAME = ".crawler_ros-interfaces.json"
LOCK_NAME = ".crawler_ros-interfaces.lock"
STAMP_FORMAT = 1

#: Seconds each subprocess may take before it is stopped (a slow machine at -j1 stays far
#: below them: one package builds in about a minute here).
TOOL_TIMEOUT = 30.0
TIMEOUTS = {"configure": 600.0, "build": 3600.0, "install": 600.0}

#: How long a second build-interfaces on the same venv waits for the first (a whole build).
LOCK_TIMEOUT = sum(TIMEOUTS.values()) * 2

#: The oldest cmake wheel_fixups.cmake runs on (IMPORTED_TARGETS, cmake_language(DEFER)).
CMAKE_MIN = (3, 21)

#: Optimised like the wheels; the generated code is compiled once per install.
BUILD_TYPE = "Release"

#: CMake packages of the ROS wheels the build finds: (package, the extra that brings it).
CMAKE_PACKAGES = (
    *(("ament_cmake", "interfaces"), ("ament_cmake_ros", "interfaces"),
      ("rosidl_cmake", "interfaces"), ("python_cmake_module", "interfaces")),
    *((g, "interfaces") for g in ("rosidl_generator_c", "rosidl_typesupport_fastrtps_c",
                                  "rosidl_typesupport_introspection_c", "rosidl_typesupport_c",
                                  "rosidl_generator_py")),
    *((m, "ros") for m in ("builtin_interfaces", "std_msgs", "geometry_msgs", "trajectory_msgs",
                           "action_msgs", "service_msgs", "unique_identifier_msgs")),
)
#: What each extra brings, for the message (the words of crawler_ros.requirements).
WHAT = {x: EXTRAS[x][0] for x in ("ros", "interfaces")}
#: Python modules the generators import that only the interfaces extra brings.
PYTHON_MODULES = ("ament_package", "catkin_pkg")

#: Distributions whose version goes into the digest besides every ``ros-*`` one.
OTHER_DISTRIBUTIONS = ("numpy", "catkin-pkg", "empy", "lark", "lark-parser")


class BuildError(Exception):
    """build-interfaces cannot go on; the message is one line for the user."""


class MissingError(BuildError):
    """Something to install first; the message says what and how: ``needs X: command``."""


@dataclass
class Outcome:
    """What a run did."""

    prefix: Path
    built: bool  # False: everything was up to date
    seconds: dict[str, dict[str, float]] = field(default_factory=dict)  # package -> stage -> s
    size_bytes: int = 0
    stamp: dict[str, Any] = field(default_factory=dict)


# --- the environment ---------------------------------------------------------------------


def venv_prefix() -> Path:
    """The prefix of the running interpreter's virtual environment."""
    if sys.prefix == sys.base_prefix:
        raise BuildError("no virtual environment is active: build-interfaces is for the pip "
                         "path and installs into one (python3 -m venv .venv && .venv/bin/pip "
                         "install 'crawler_ros[ros,interfaces]' && .venv/bin/crawler-ros "
                         "build-interfaces); a ROS install has these packages from its "
                         "distribution")
    return Path(sys.prefix)


def build_env(prefix: Path) -> dict[str, str]:
    """The environment of the build's subprocesses: the prefix alone for ament and CMake, no
    sourced ROS install's Python path, no outer make's job server, C messages."""
    env = dict(os.environ)
    for name in ("PYTHONPATH", "COLCON_PREFIX_PATH", "MAKEFLAGS", "MFLAGS", "MAKELEVEL",
                 "DESTDIR"):
        env.pop(name, None)
    env.update({"AMENT_PREFIX_PATH": str(prefix), "CMAKE_PREFIX_PATH": str(prefix),
                "LC_ALL": "C"})
    return env


def apt_line(packages: list[str]) -> str:
    """The command that installs Debian ``packages``."""
    sudo = "" if os.geteuid() == 0 else "sudo "
    return f"{sudo}apt-get install -y {' '.join(packages)}"


def _and(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def check_tools(env: dict[str, str]) -> dict[str, str]:
    """The executables the build runs, found on PATH (``CC``/``CXX`` if set); if any is
    missing, or the Python headers, one error with the apt-get line that brings them."""
    path = env.get("PATH", "")
    wanted = {
        "cmake": (["cmake"], "cmake"),
        "make": (["make", "gmake"], "make"),
        "cc": ([shlex.split(env["CC"])[0]] if env.get("CC") else ["cc", "gcc"], "gcc"),
        "c++": ([shlex.split(env["CXX"])[0]] if env.get("CXX") else ["c++", "g++"], "g++"),
    }
    found: dict[str, str] = {}
    missing: list[tuple[str, str]] = []
    for role, (names, package) in wanted.items():
        where = next((w for w in (shutil.which(n, path=path) for n in names) if w), None)
        if where is None:
            missing.append((names[0], package))
        else:
            found[role] = where
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        missing.append((f"the Python headers ({include}/Python.h)", "python3-dev"))
    if missing:
        raise MissingError(f"needs {_and([m[0] for m in missing])}: "
                           f"{apt_line([m[1] for m in missing])}")
    return found


def check_wheels(prefix: Path) -> None:
    """The ROS wheels the build needs are installed (their CMake packages, two modules)."""
    share = prefix / "share"
    missing = [(p, extra) for p, extra in CMAKE_PACKAGES
               if not any((share / p / "cmake" / f"{p}{s}").is_file()
                          for s in ("Config.cmake", "-config.cmake"))]
    missing += [(m, "interfaces") for m in PYTHON_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        extras = [x for x in ("ros", "interfaces") if any(e == x for _p, e in missing)]
        names = [p for p, _e in missing]
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        raise MissingError(f"needs {' and '.join(WHAT[x] for x in extras)} (missing: {shown}): "
                           f"pip install 'crawler_ros[{','.join(extras)}]'")


def _first_line(cmd: list[str], env: dict[str, str]) -> str:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=TOOL_TIMEOUT,
                             stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise BuildError(f"{cmd[0]} --version did not answer in {TOOL_TIMEOUT:.0f} s") from None
    except OSError as e:
        raise BuildError(f"{cmd[0]}: {e.strerror}") from None
    lines = (out.stdout or out.stderr).strip().splitlines()
    if out.returncode != 0 or not lines:
        raise BuildError(f"{' '.join(cmd)} failed (exit {out.returncode})")
    return lines[0].strip()


def tool_versions(tools: dict[str, str], env: dict[str, str]) -> dict[str, str]:
    """The first line of ``TOOL --version`` of each tool; cmake must be recent enough."""
    versions = {role: _first_line([exe, "--version"], env) for role, exe in tools.items()}
    m = re.search(r"(\d+)\.(\d+)", versions["cmake"])
    if m is None or (int(m.group(1)), int(m.group(2))) < CMAKE_MIN:
        need = ".".join(map(str, CMAKE_MIN))
        raise MissingError(f"needs cmake >= {need}, found {versions['cmake']!r} "
                           f"({tools['cmake']})")
    return versions


def wheel_versions() -> list[str]:
    """``name==version`` of every ROS wheel and of the Python packages the generators use."""
    found = set()
    for dist in importlib.metadata.distributions():
        name = re.sub(r"[-_.]+", "-", str(dist.metadata["Name"] or "")).lower()
        if name.startswith("ros-") or name in OTHER_DISTRIBUTIONS:
            found.add(f"{name}=={dist.version}")
    return sorted(found)


def sources_digest() -> str:
    """SHA-256 of the definitions, the shared CMake and this module (paths and bytes)."""
    h = hashlib.sha256()
    files = sorted(p for p in DEFINITIONS.rglob("*") if p.is_file() and "__pycache__" not in
                   p.parts)
    for path in (*files, *sorted(CMAKE.glob("*.cmake")), Path(__file__).resolve()):
        h.update(str(path.relative_to(HERE)).encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def digest(tools: dict[str, str], wheels: list[str]) -> str:
    """The digest a stamp must hold for the installed packages to be up to date."""
    what = {"format": STAMP_FORMAT, "sources": sources_digest(), "tools": tools,
            "wheels": wheels, "python": sys.version, "prefix": sys.prefix,
            "build_type": BUILD_TYPE}
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


# --- the stamp: what is ours -------------------------------------------------------------


def _valid_entry(entry: object) -> bool:
    return (isinstance(entry, str) and bool(entry) and not entry.startswith("/")
            and all(part not in ("", ".", "..") for part in entry.split("/")))


def read_stamp(prefix: Path) -> dict[str, Any] | None:
    """The stamp of the prefix, or None if there is none or it is not one we wrote (a
    stamp is input too: every entry must be a plain relative path)."""
    try:
        fd = os.open(prefix / STAMP_NAME, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    with os.fdopen(fd, "rb") as f:
        raw = f.read(1 << 20)  # a stamp is a few kB
    try:
        stamp = json.loads(raw)
    except ValueError:
        return None
    if (not isinstance(stamp, dict) or stamp.get("format") != STAMP_FORMAT
            or not isinstance(stamp.get("entries"), dict)
            or not all(isinstance(v, list) and all(_valid_entry(e) for e in v)
                       for v in stamp["entries"].values())):
        return None
    return stamp


def write_stamp(prefix: Path, stamp: dict[str, Any]) -> None:
    """Write the stamp atomically (temporary file, then rename)."""
    tmp = prefix / f"{STAMP_NAME}.{os.getpid()}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    with os.fdopen(fd, "w") as f:
        json.dump(stamp, f, indent=1, sort_keys=True)
        f.write("\n")
    os.replace(tmp, prefix / STAMP_NAME)


def up_to_date(stamp: dict[str, Any] | None, want: str, prefix: Path) -> bool:
    """The stamp says a complete install of this digest, and everything it lists is there."""
    return (stamp is not None and stamp.get("state") == "installed"
            and stamp.get("digest") == want
            and sorted(stamp["entries"]) == sorted(PACKAGES)
            and all(os.path.lexists(prefix / e) for v in stamp["entries"].values() for e in v))


@contextlib.contextmanager
def locked(prefix: Path, timeout: float = 0.0,
           say: Callable[[str], None] = lambda line: None) -> Iterator[None]:
    """Hold the prefix's build lock, waiting up to ``timeout`` seconds for another
    build-interfaces to finish (then it is an error)."""
    fd = os.open(prefix / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC,
                 0o644)
    try:
        deadline, told = time.monotonic() + timeout, False
        while True:  # bounded by the deadline
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as e:
                if e.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
            if time.monotonic() >= deadline:
                raise BuildError(f"another build-interfaces is running on {prefix}"
                                 + (f" (waited {timeout:.0f} s)" if timeout else ""))
            if not told:
                say(f"waiting for another build-interfaces on {prefix} ...")
                told = True
            time.sleep(0.2)
        yield
    finally:
        os.close(fd)


# --- running the build -------------------------------------------------------------------

_NOISE = re.compile(r"^(g?make(\[\d+\])?: |-- |See also |Call Stack|\s*$)")
_EXCEPTION = re.compile(r"^\s*[A-Za-z_][\w.]*(Error|Exception|Invalid\w*|Exit)\b.*:")


def _paragraph(lines: list[str]) -> str:
    """The lines up to the first blank one (or make's or CMake's chatter), as one line."""
    out = []
    for line in lines:
        if _NOISE.match(line):
            break
        out.append(line.strip())
    return " ".join(out)


def last_meaningful_line(log: Path, limit: int = 300) -> str:
    """What went wrong, from a build log: the exception of a generator's traceback, else a
    CMake error with its reason, else a compiler's error, else the last line that is not
    make's or CMake's chatter."""
    with open(log, "rb") as f:
        f.seek(max(0, os.path.getsize(log) - (256 << 10)))  # the tail is enough, and bounded
        lines = f.read().decode("utf-8", "replace").splitlines()

    def last(test: Callable[[str], bool]) -> int:
        return next((i for i in range(len(lines) - 1, -1, -1) if test(lines[i])), -1)

    cmake_error = last(lambda s: s.startswith("CMake Error"))
    traceback = last(lambda s: s.strip().startswith("Traceback (most recent call last)"))
    text = ""
    if traceback > cmake_error:
        at = next((i for i in range(traceback + 1, len(lines)) if _EXCEPTION.match(lines[i])),
                  -1)
        text = _paragraph(lines[at:]) if at >= 0 else ""
    if not text and cmake_error >= 0:
        rest = lines[cmake_error + 1:]
        reason = _paragraph(rest[next((i for i, s in enumerate(rest) if s.strip()), 0):])
        text = f"{lines[cmake_error].strip()} {reason}"
    if not text:
        at = last(lambda s: bool(re.search(r"\berror\b", s, re.I)) and not _NOISE.match(s))
        at = at if at >= 0 else last(lambda s: not _NOISE.match(s))
        text = lines[at] if at >= 0 else "no output"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """End a subprocess and everything it started (its own session)."""
    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(wait)
            return
        except subprocess.TimeoutExpired:
            continue


def run_logged(cmd: list[str], log: Path, env: dict[str, str], timeout: float,
               what: str) -> float:
    """Run ``cmd`` with its output appended to ``log``; seconds taken. A non-zero exit or a
    timeout is a BuildError naming the log and its meaningful line."""
    start = time.monotonic()
    with open(log, "ab") as out:
        out.write(f"$ {shlex.join(cmd)}\n".encode())
        out.flush()
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env, start_new_session=True)
        try:
            code = proc.wait(timeout)
        except subprocess.TimeoutExpired:
            _stop(proc)
            raise BuildError(f"{what} took longer than {timeout:.0f} s and was stopped "
                             f"(log: {log})") from None
        except BaseException:  # Ctrl-C: nothing keeps running
            _stop(proc)
            raise
    if code != 0:
        raise BuildError(f"{what} failed: {last_meaningful_line(log)} (log: {log})")
    return time.monotonic() - start


def build_package(package: str, source: Path, build_root: Path, destdir: Path, prefix: Path,
                  env: dict[str, str], cmake: str, jobs: int) -> dict[str, float]:
    """Configure ``source`` (a package's definitions) in ``build_root/package``, build it,
    and install it with ``DESTDIR=destdir``; seconds per stage. Its log is
    ``build_root/package.log``."""
    import numpy  # the generator compiles against this environment's numpy

    build = build_root / package
    build.mkdir(parents=True, exist_ok=True)
    log = build_root / f"{package}.log"
    configure = [
        cmake, "-S", str(source), "-B", str(build), "-G", "Unix Makefiles",
        f"-DCMAKE_INSTALL_PREFIX={prefix}", f"-DCMAKE_PREFIX_PATH={prefix}",
        f"-DCMAKE_BUILD_TYPE={BUILD_TYPE}", "-DBUILD_TESTING=OFF",
        f"-DPython3_EXECUTABLE={sys.executable}",
        f"-DCMAKE_PROJECT_INCLUDE={FIXUPS}", f"-DCRAWLER_ROS_CMAKE={CMAKE}",
        f"-DCRAWLER_ROS_PYTHON_INCLUDE={sysconfig.get_paths()['include']}",
        f"-DCRAWLER_ROS_NUMPY_INCLUDE={numpy.get_include()}",
    ]
    seconds = {"configure": run_logged(configure, log, env, TIMEOUTS["configure"],
                                       f"{package}: configure")}
    seconds["build"] = run_logged([cmake, "--build", str(build), "-j", str(jobs)], log, env,
                                  TIMEOUTS["build"], f"{package}: build")
    seconds["install"] = run_logged([cmake, "--install", str(build)], log,
                                    {**env, "DESTDIR": str(destdir)}, TIMEOUTS["install"],
                                    f"{package}: install")
    return seconds


# --- moving into place -------------------------------------------------------------------


def _order(entry: str) -> int:
    """Install order: the rest, then the Python package, then the ament index markers."""
    return 2 if "/resource_index/" in entry else 1 if "-packages/" in entry else 0


def staged_entries(package: str, staged: Path) -> list[str]:
    """What a staged package installs, relative to the prefix: its own directories whole
    (``share/<package>``, ``.../site-packages/<package>``, its egg-info), every other file
    one by one (``lib/lib<package>__*.so``, the ament index markers); in install order."""
    entries: list[str] = []

    def walk(directory: Path) -> None:
        for child in sorted(directory.iterdir()):
            rel = child.relative_to(staged).as_posix()
            own = child.name == package or child.name.startswith(f"{package}-")
            if child.is_dir() and not child.is_symlink() and not own:
                walk(child)
            else:
                entries.append(rel)

    walk(staged)
    return sorted(entries, key=_order)


def foreign_entries(prefix: Path, new: dict[str, list[str]],
                    old: dict[str, list[str]]) -> list[str]:
    """The entries to install that exist in the prefix but are not ours (per the stamp)."""
    return [e for p, v in new.items() for e in v
            if os.path.lexists(prefix / e) and e not in old.get(p, [])]


def move_into_place(prefix: Path, staging: Path, new: dict[str, list[str]],
                    old: dict[str, list[str]], trash: Path) -> None:
    """Replace each package's old entries by its staged ones. A package is unpublished first
    (ament markers, then Python package, gone), then its files arrive, Python and markers
    last: at any moment it is complete, or absent."""
    forced = 0
    for package, entries in new.items():
        staged = Path(f"{staging / package}{prefix}")
        gone = sorted(old.get(package, []), key=_order, reverse=True)
        for n, entry in enumerate(gone):  # aside, in one rename each, then deleted
            if os.path.lexists(prefix / entry):
                os.replace(prefix / entry, trash / f"{package}.{n}")
        for entry in entries:
            dest = prefix / entry
            dest.parent.mkdir(parents=True, exist_ok=True)
            if os.path.lexists(dest):  # --force over something that was not ours
                forced += 1
                os.replace(dest, trash / f"{package}.forced.{forced}")
            os.replace(staged / entry, dest)


def installed_size(prefix: Path, entries: dict[str, list[str]]) -> int:
    """Bytes of every installed file."""
    total = 0
    for entry in (e for v in entries.values() for e in v):
        path = prefix / entry
        files = path.rglob("*") if path.is_dir() and not path.is_symlink() else [path]
        total += sum(f.lstat().st_size for f in files if f.is_file() and not f.is_symlink())
    return total


# --- the command -------------------------------------------------------------------------


def build_interfaces(jobs: int = 2, force: bool = False,
                     say: Callable[[str], None] = lambda line: None,
                     lock_timeout: float = LOCK_TIMEOUT) -> Outcome:
    """Build and install ``PACKAGES`` into the running virtual environment, unless its stamp
    says they are up to date (``force``: rebuild anyway, and replace what is in the way). A
    build running on the same venv is waited for, up to ``lock_timeout`` seconds."""
    if not 1 <= jobs <= 64:
        raise BuildError(f"--jobs must be in 1..64, got {jobs}")
    prefix = venv_prefix()
    env = build_env(prefix)
    tools = check_tools(env)
    check_wheels(prefix)
    with locked(prefix, lock_timeout, say):
        want = digest(tool_versions(tools, env), wheel_versions())
        stamp = read_stamp(prefix)
        if not force and stamp is not None and up_to_date(stamp, want, prefix):
            return Outcome(prefix, built=False, size_bytes=int(stamp.get("size_bytes", 0)),
                           stamp=stamp)
        old: dict[str, list[str]] = stamp["entries"] if stamp is not None else {}
        return _build_and_install(prefix, env, tools["cmake"], jobs, force, want, old, say)


def _build_and_install(prefix: Path, env: dict[str, str], cmake: str, jobs: int, force: bool,
                       want: str, old: dict[str, list[str]],
                       say: Callable[[str], None]) -> Outcome:
    build_root = Path(tempfile.mkdtemp(prefix="crawler_ros-interfaces-"))
    staging = Path(tempfile.mkdtemp(prefix=".crawler_ros-interfaces-staging-", dir=prefix))
    outcome = Outcome(prefix, built=True)
    done = False
    try:
        for package in PACKAGES:
            say(f"{package}: configure, build (-j{jobs}) ...")
            outcome.seconds[package] = build_package(
                package, DEFINITIONS / package, build_root, staging / package, prefix, env,
                cmake, jobs)
            s = outcome.seconds[package]
            say(f"{package}: configured in {s['configure']:.1f} s, built in "
                f"{s['build']:.1f} s, staged in {s['install']:.1f} s")
        new = {p: staged_entries(p, Path(f"{staging / p}{prefix}")) for p in PACKAGES}
        theirs = foreign_entries(prefix, new, old)
        if theirs and not force:
            raise BuildError(f"{prefix / theirs[0]} exists and build-interfaces did not "
                             f"install it ({len(theirs)} such paths): remove them, or "
                             "--force replaces them")
        trash = staging / ".trash"
        trash.mkdir()
        record = {"format": STAMP_FORMAT, "digest": want, "state": "installing",
                  "entries": {p: sorted(set(old.get(p, [])) | set(new[p])) for p in PACKAGES}}
        write_stamp(prefix, record)  # from here on, a crash leaves a list of what is ours
        move_into_place(prefix, staging, new, old, trash)
        outcome.size_bytes = installed_size(prefix, new)
        outcome.stamp = {**record, "state": "installed", "entries": new,
                         "built_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                         "seconds": outcome.seconds, "size_bytes": outcome.size_bytes,
                         "jobs": jobs}
        write_stamp(prefix, outcome.stamp)
        done = True
        return outcome
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if done:  # a failed build keeps its directory: the error names its log
            shutil.rmtree(build_root, ignore_errors=True)
