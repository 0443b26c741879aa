"""One build at a time per output: a second build into a folder or file that a live build is
writing is refused in one line naming the holder, instead of simulating every scene twice."""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import logging
import os
import re
import socket
from pathlib import Path

from ..errors import SettingsError

log = logging.getLogger(__name__)


def parse_shard(shard: str | None) -> tuple[int, int] | None:
    """``"i/n"`` (the i-th of n parts of a build, 0-based) as ``(i, n)``; None for a whole build."""
    if shard is None:
        return None
    m = re.fullmatch(r"(\d+)/(\d+)", str(shard))
    if not m or not 0 <= int(m.group(1)) < int(m.group(2)):
        raise SettingsError(f"shard must look like 'i/n' with 0 <= i < n, got {shard!r}")
    return int(m.group(1)), int(m.group(2))


def lock_path(target, shard: str | None = None) -> Path:
    """The lock file of a build of ``target`` (a folder or a file), beside it: hidden, one per
    shard, since the shards of one build (``shard="i/n"``) run side by side by design."""
    parse_shard(shard)                      # a malformed shard is refused before any file is made
    target = Path(target)
    # a "-" keeps the name out of remove_stale_temporaries' pattern for half-written files
    tag = "all" if shard in (None, "0/1") else "shard-" + str(shard).replace("/", "-of-")
    return target.with_name(f".{target.name}.{tag}.lock")


@contextlib.contextmanager
def build_lock(target, shard: str | None = None):
    """Hold the lock of ``target``'s build (``shard``) while the block runs.

    The lock is the kernel's (``flock``) on the lock file, so it is released when its process
    ends in any way, ``kill -9`` included; the file holds who took it. A build that finds the
    lock held refuses to start (``SettingsError``, naming the holder). One that finds the file
    still naming a holder (a build that was killed) takes it over and says so. A build that ends
    normally empties the file; the empty file stays (removing it would let two builds lock two
    different files)."""
    path = lock_path(target, shard)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 512, 0).decode(errors="replace").strip() or "another process"
            raise SettingsError(f"{target}: another build is writing it ({holder}); wait for it to end, or stop it "
                                "(a build stopped in any way resumes where it was)") from None
        left = os.pread(fd, 512, 0).decode(errors="replace").strip()
        if left:
            log.warning("%s: taking over the lock a build that did not end left (%s)", target, left)
        me = (f"pid {os.getpid()} on {socket.gethostname()}, "
              f"since {datetime.datetime.now().isoformat(timespec='seconds')}").encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, me, 0)
        try:
            yield path
        finally:
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)                       # releases the flock
