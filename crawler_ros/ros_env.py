"""Keeping ROS 2 on this machine: localhost-only discovery and a domain of one's own; a
bad ROS environment refused in one line before anything starts.

No ROS import: this sets up the environment before rclpy reads it.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

LOCK_DIR = Path(tempfile.gettempdir()) / "crawler_ros_domains"
#: The domains handed out unless CRAWLER_ROS_DOMAINS says otherwise (LOW-HIGH, inclusive).
DOMAINS_VARIABLE = "CRAWLER_ROS_DOMAINS"
DEFAULT_DOMAINS = range(10, 100)
#: The highest ROS_DOMAIN_ID the DDS port mapping allows on Linux.
MAX_DOMAIN_ID = 232


class DomainRangeError(ValueError):
    """A CRAWLER_ROS_DOMAINS value that is not a range of domain IDs (one line)."""


def domain_range(value: str | None = None) -> range:
    """The domains to choose from: ``value`` (default: $CRAWLER_ROS_DOMAINS) as ``LOW-HIGH``
    (inclusive, ``N`` for one), within 0..MAX_DOMAIN_ID; 10-99 when unset or empty."""
    text = os.environ.get(DOMAINS_VARIABLE, "") if value is None else value
    if not text.strip():
        return DEFAULT_DOMAINS
    low, sep, high = text.strip().partition("-")
    if not sep:
        high = low
    digits = [x.strip() for x in (low, high)]
    if not (all(x.isascii() and x.isdigit() for x in digits) and len(low + high) <= 8
            and int(low) <= int(high) <= MAX_DOMAIN_ID):
        shown = text if len(text) <= 40 else text[:40] + "..."
        raise DomainRangeError(f"{DOMAINS_VARIABLE}={shown!r}: expected LOW-HIGH, domain IDs "
                               f"in 0..{MAX_DOMAIN_ID} with LOW <= HIGH (e.g. 10-99)")
    return range(int(low), int(high) + 1)


class LockFileError(RuntimeError):
    """A lock directory or file that is not safely ours (one line)."""


def _lock_dir(path: Path) -> int:
    """The lock directory, opened (created 0700 if missing); refused unless it is a real
    directory of this user that others cannot write to."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError as e:
        raise LockFileError(f"{path}: not a directory of ours ({e.strerror})") from None
    st = os.fstat(fd)
    if st.st_uid != os.geteuid() or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        os.close(fd)
        raise LockFileError(f"{path}: owned by another user or writable by others; "
                            "remove it or set TMPDIR")
    return fd


def _open_lock(dir_fd: int, name: str) -> int:
    """A lock file inside the directory: never through a symlink, never truncated, only a
    regular file of this user."""
    fd = os.open(name, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600,
                 dir_fd=dir_fd)
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_uid != os.geteuid():
        os.close(fd)
        raise LockFileError(f"{LOCK_DIR}/{name}: not a regular file of ours")
    return fd


class Domain:
    """A ROS_DOMAIN_ID that no other process holds (a lock file each), from ``domains``
    (default: ``domain_range()``, 10..99 unless CRAWLER_ROS_DOMAINS says otherwise)."""

    def __init__(self, lock_dir: Path | None = None, domains: range | None = None) -> None:
        directory = LOCK_DIR if lock_dir is None else lock_dir
        ids = domain_range() if domains is None else domains
        dir_fd = _lock_dir(directory)
        try:
            start = os.getpid() % len(ids)
            for i in range(len(ids)):  # bounded
                domain = ids[(start + i) % len(ids)]
                try:
                    fd = _open_lock(dir_fd, f"{domain}.lock")
                except OSError as e:
                    if e.errno == errno.ELOOP:  # a planted symlink: not ours, skip it
                        continue
                    raise
                except LockFileError:
                    continue
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    os.close(fd)
                    continue
                self.id, self._fd = domain, fd
                return
        finally:
            os.close(dir_fd)
        raise RuntimeError(f"no free ROS_DOMAIN_ID in {ids.start}..{ids.stop - 1} (set "
                           f"{DOMAINS_VARIABLE}=LOW-HIGH for others)")

    def close(self) -> None:
        """Release the domain."""
        if self._fd >= 0:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = -1


def localhost_only() -> None:
    """Default this process to localhost-only DDS discovery (explicit settings win)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


#: What rcl accepts for ROS_AUTOMATIC_DISCOVERY_RANGE (anything else: a warning, and rcl
#: quietly assumes LOCALHOST).
DISCOVERY_RANGES = ("SUBNET", "LOCALHOST", "OFF", "SYSTEM_DEFAULT")
#: The largest domain whose ports fit with Fast DDS's default port base (7400 + 250 * id).
MAX_DOMAIN_ID = 232
#: A value quoted in a message is cut to this many characters.
QUOTE = 40


def _quoted(value: str) -> str:
    return repr(value[:QUOTE] + ("..." if len(value) > QUOTE else ""))


def environment_problem(environ: Mapping[str, str] | None = None) -> str | None:
    """What is wrong with the ROS environment, in one line, or None: checked before rclpy
    starts, because rcl fails on these late (an RCLError), exits on its own (a foreign
    RMW_IMPLEMENTATION: status 102) or quietly assumes something else."""
    env = os.environ if environ is None else environ
    domain = env.get("ROS_DOMAIN_ID", "")
    if domain.strip() and not (re.fullmatch(r"[0-9]{1,4}", domain.strip())
                               and int(domain) <= MAX_DOMAIN_ID):
        return (f"ROS_DOMAIN_ID={_quoted(domain)} is not an integer in 0..{MAX_DOMAIN_ID} "
                "(unset it for the default, 0)")
    scope = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    if scope and scope not in DISCOVERY_RANGES:
        return (f"ROS_AUTOMATIC_DISCOVERY_RANGE={_quoted(scope)} is not one of "
                f"{', '.join(DISCOVERY_RANGES)}")
    only = env.get("ROS_LOCALHOST_ONLY", "")
    if only not in ("", "0", "1"):
        return f"ROS_LOCALHOST_ONLY={_quoted(only)} is not 0 or 1 (it is deprecated: unset it)"
    peers = env.get("ROS_STATIC_PEERS", "")
    for peer in peers.split(";"):
        if peer and not re.fullmatch(r"[A-Za-z0-9.:\[\]%_-]{1,255}", peer):
            return (f"ROS_STATIC_PEERS={_quoted(peers)}: {_quoted(peer)} is not an address "
                    "or a host name (entries are separated by ';')")
    rmw = env.get("RMW_IMPLEMENTATION", "")
    if rmw:
        known = installed_rmws(env)
        if known and rmw not in known:
            return (f"RMW_IMPLEMENTATION={_quoted(rmw)} is not installed here (installed: "
                    f"{', '.join(known)}; unset it for the default)")
    return None


def installed_rmws(environ: Mapping[str, str] | None = None) -> list[str]:
    """The RMW implementations of the ament index (AMENT_PREFIX_PATH), as rmw_implementation
    finds them; empty if the index says nothing."""
    env = os.environ if environ is None else environ
    found: set[str] = set()
    for prefix in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        index = Path(prefix) / "share" / "ament_index" / "resource_index" / "rmw_typesupport"
        try:
            found.update(p.name for p in index.iterdir() if p.name.startswith("rmw_")
                         and p.name != "rmw_implementation")
        except OSError:
            continue
    return sorted(found)
