"""Files the commands write (figures, recordings, atlases), written one way: never over an
existing file without ``force``, never through a symlink, never half-made.

The content is written into a private temporary directory beside the target, then put in
place in one step: a new name is hard-linked (so a file that appeared meanwhile is never
replaced), ``force`` renames over the old one (a symlink there is replaced itself, never
followed). No ROS import.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path


class OutputError(ValueError):
    """An output that cannot be written as asked (one line)."""


def check(path: Path, suffixes: Sequence[str], force: bool = False, what: str = "file") -> None:
    """Refuse ``path`` up front: a suffix other than ``suffixes`` (the name is used as given,
    never completed), a directory, a parent that is not a directory, or an existing file
    without ``force``."""
    shown = str(path)[:200]
    if path.suffix.lower() not in suffixes:
        raise OutputError(f"{shown}: a {what} is written to a name ending in "
                          f"{' or '.join(suffixes)} (the suffix picks the format)")
    if path.is_dir() and not path.is_symlink():
        raise OutputError(f"{shown} is a directory; not replacing it")
    if not (path.parent if str(path.parent) else Path(".")).is_dir():
        raise OutputError(f"{shown}: {str(path.parent)[:200]} is not a directory")
    if (path.exists() or path.is_symlink()) and not force:
        raise OutputError(f"{shown} exists; nothing is ever overwritten (--force replaces it)")


def write_new(path: Path, write: Callable[[Path], None], force: bool = False) -> None:
    """``write(tmp)`` into a temporary file beside ``path``, then put it in place (see the
    module docstring). OutputError if ``path`` appeared meanwhile (without ``force``)."""
    parent = path.parent if str(path.parent) else Path(".")
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name[:100]}.", dir=parent))  # 0700, ours
    try:
        tmp = tmpdir / path.name
        write(tmp)
        if force:
            os.replace(tmp, path)
            return
        try:
            os.link(tmp, path, follow_symlinks=False)
        except FileExistsError:
            raise OutputError(f"{str(path)[:200]} appeared meanwhile; not overwriting it"
                              ) from None
        except OSError as e:
            if e.errno not in (errno.EPERM, errno.ENOTSUP, errno.EXDEV):
                raise
            # no hard links here (e.g. vfat): claim the name exclusively, then rename
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
            os.close(fd)
            os.replace(tmp, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
