"""Write files so that an interrupted job never leaves a half-written output behind."""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from pathlib import Path


def fsync_path(path) -> None:
    """Push a file's (or folder's) contents to the disk, so that a rename after it survives a power loss."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def current_umask() -> int:
    """The process's umask, read without changing it (``os.umask`` sets it to read it, which
    another thread could see), from /proc where there is one."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    The temporary file is hidden (its name starts with a dot) and keeps the target's suffix, so
    writers that pick a format by extension (OpenCV, h5py) behave the same. It is synced to disk
    before the rename, so ``path`` holds the old content or the whole new one, even after a crash.
    The file gets an ordinary file's mode (0666 less the umask: 0644 under umask 022), not the
    owner-only mode of ``mkstemp``, so a shared results folder stays readable to the rest of a lab.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix or ".tmp",
                               dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        fsync_path(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


# the names atomic_path gives its temporaries: ".<target name>.<8 random characters><suffix>"
_TEMPORARY = re.compile(r"^\..+\.[a-z0-9_]{8}\.[A-Za-z0-9]+$")


def remove_stale_temporaries(folder) -> int:
    """Delete the temporaries of writes that never finished under ``folder`` (a process killed with
    ``kill -9``, or ended with ``os._exit``, cannot remove its own); returns how many. A resumed
    build calls it first, so its output ends up as an uninterrupted build's."""
    removed = 0
    for path in Path(folder).rglob(".*"):
        if path.is_file() and _TEMPORARY.match(path.name):
            path.unlink(missing_ok=True)
            removed += 1
    return removed


def write_text_atomic(path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
