"""Output files: written whole under a temporary name, then given the name asked for.

The rules every output follows: the name is the one given (a format's suffix is never
added), an existing file is replaced only with ``force``, a symbolic link at the name is
never followed (nor replaced), and the file appears whole or not at all: it is written in a
private temporary directory beside the target and then linked to its name (which fails if
something appeared there meanwhile) or, with ``force``, renamed over it.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from collections.abc import Collection, Iterator
from contextlib import contextmanager
from pathlib import Path


class OutputError(ValueError):
    """An output that cannot be written where asked; ``field`` names the option."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return (type(self), (self.field, self.reason))


def check_new(path: Path, force: bool, field: str,
              suffixes: Collection[str] | None = None) -> None:
    """Refuse ``path`` up front: a symbolic link, a directory, a suffix not among
    ``suffixes`` (lower case, no dot), a missing parent directory, or (without ``force``)
    an existing file."""
    shown = str(path)[:300]
    if path.is_symlink():
        raise OutputError(field, f"{shown} is a symbolic link; not followed")
    if path.is_dir():
        raise OutputError(field, f"{shown} is a directory; not replacing it")
    if suffixes is not None and path.suffix.lower().lstrip(".") not in suffixes:
        raise OutputError(field, f"{shown}: the name must end in one of "
                                 f"{', '.join('.' + s for s in sorted(suffixes))} (it is used "
                                 f"as given; nothing is added)")
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(field, f"{str(parent)[:300]} is not a directory")
    if path.exists() and not force:
        raise OutputError(field, f"{shown} exists; pass --force to replace it")


def publish(tmp: Path, path: Path, force: bool, field: str) -> None:
    """Give the finished file ``tmp`` the name ``path`` (same file system): linked, never
    over what appeared meanwhile, or with ``force`` renamed over it (a symbolic link there
    is replaced itself, never written through; ``check_new`` refuses one up front)."""
    if force:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path, follow_symlinks=False)
    except FileExistsError:
        raise OutputError(field, f"{str(path)[:300]} appeared meanwhile; not overwriting "
                                 f"it") from None
    except OSError as e:
        if e.errno not in (errno.EPERM, errno.ENOTSUP, errno.EXDEV):
            raise
        # no hard links here (e.g. vfat): claim the name exclusively, then rename
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        os.close(fd)
        os.replace(tmp, path)


@contextmanager
def new_output(path: Path, force: bool, field: str,
               suffixes: Collection[str] | None = None) -> Iterator[Path]:
    """A temporary path (same name, in a private directory beside ``path``) to write the
    output to; on leaving the block without an error it is published as ``path``."""
    check_new(path, force, field, suffixes)
    parent = path.parent if str(path.parent) else Path(".")
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name[:100]}.", dir=parent))  # 0700, ours
    try:
        tmp = tmpdir / path.name
        yield tmp
        if path.is_symlink():  # planted while the output was being made
            raise OutputError(field, f"{str(path)[:300]} became a symbolic link; not "
                                     f"followed")
        publish(tmp, path, force, field)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
