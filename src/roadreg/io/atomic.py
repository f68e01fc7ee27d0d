"""Atomic file writes: a failed write never leaves a half-written file behind."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from roadreg.errors import InputError


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it replaces `path` in one rename.

    The temporary name keeps the target's suffixes so that writers that pick a
    format by extension (laspy, OpenCV) behave as for the final name.
    """
    path = Path(path)
    check_writable_dir(path.parent)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix="".join(path.suffixes[-2:]) or ".tmp",
                                   dir=path.parent)
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror or exc}", path) from None
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the mode a plain open() would
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except OSError as exc:  # a full disk, a folder where the file should go: the old file stays as it was
        raise InputError(f"could not write: {exc.strerror or exc}", path) from None
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def check_writable_dir(folder: str | Path) -> None:
    """InputError unless `folder` is, or can be made as, a folder this process may write in: checked before
    any work, so that a run does not end in an error after minutes."""
    folder = Path(folder)
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError("is a file, not a folder", existing)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError("cannot write here: permission denied", existing)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | Path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))
