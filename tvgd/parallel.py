"""Work spread over processes, for the dataset builders and converters.

``ordered_map`` runs a function over tasks on ``workers`` processes and yields the results in
task order, so that what a builder writes never depends on how many workers ran it, or where.
Where the tasks run is joblib's choice of backend:

- by default, local processes (joblib's loky backend: fresh interpreters, reused between tasks,
  started lazily); one worker runs in this process;
- inside ``with cluster(address):``, a Dask cluster (joblib's Dask backend on a
  ``distributed.Client``): a scheduler address (``tcp://host:8786``) for a cluster across
  machines, or ``local:N`` for N worker processes on this machine. Workers must see the builder's
  output folder (a shared file system), since each task writes its own part there.

A local worker whose parent dies (``kill -9``, out of memory) exits within a second instead of
finishing its queue for nobody.

``shard_slice`` cuts a task list into contiguous parts for builds spread over machines by hand;
``build_in_chunks`` is the resumable, shardable chunked build of the simulated tactile datasets.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import threading
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Callable, Iterable, Iterator

from tqdm.auto import tqdm

from .io.atomic import atomic_path, remove_stale_temporaries
from .io.errors import DataFormatError, SettingsError
from .io.lock import build_lock, parse_shard

log = logging.getLogger(__name__)
_watching = False
_on_cluster = False          # inside ``cluster()``: ordered_map sends its tasks to Dask


def _exit_with_parent() -> None:
    """Start (once per process) a thread that ends this process when its parent is gone."""
    global _watching
    if _watching:
        return
    _watching = True
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _run(fn: Callable, task):
    _exit_with_parent()
    return fn(task)


def ordered_map(fn: Callable, tasks: Iterable, workers: int | None = None, desc: str | None = None,
                unit: str = "item", progress: bool = True, total: int | None = None, done: int = 0,
                size: Callable | None = None) -> Iterator:
    """``fn(task)`` for every task, in order, on ``workers`` processes (default: all cores), with a
    progress bar over ``total`` items of which ``done`` were finished before (a resumed job).
    ``size(task)`` counts a task as that many items (e.g. the attempts of a run). ``fn`` and the
    tasks must be picklable (module-level functions, plain data)."""
    check_workers(workers)
    tasks = list(tasks)
    sizes = [size(t) if size else 1 for t in tasks]
    bar = tqdm(total=total if total is not None else done + sum(sizes), initial=done, desc=desc, unit=unit,
               disable=not progress)
    if _on_cluster:         # all of the cluster's worker threads, unless told fewer
        workers = workers or -1
    else:
        workers = min(workers or os.cpu_count() or 1, max(len(tasks), 1))
    if _on_cluster or workers > 1:
        from joblib import Parallel, delayed
        results = Parallel(n_jobs=workers, return_as="generator", batch_size=1, pre_dispatch="2*n_jobs")(
            delayed(_run)(fn, t) for t in tasks)
    else:
        results = map(fn, tasks)
    try:
        for result, n in zip(results, sizes):
            bar.update(n)
            yield result
    finally:
        if hasattr(results, "close"):        # an abandoned loop cancels the tasks not started
            results.close()
        bar.close()


def check_workers(workers) -> None:
    """``workers`` is None (all cores) or a positive number of processes."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SettingsError(f"workers must be a positive number of processes, or null for all cores; got {workers!r}")


# how long a scheduler address may take to answer before the build is refused
CONNECT_TIMEOUT_S = 10


@contextmanager
def cluster(address: str | None):
    """Run every ``ordered_map`` inside the block on a Dask cluster: ``address`` is a scheduler's
    (``tcp://host:8786``) or ``local:N`` (N worker processes started here, one thread each). None
    changes nothing (local processes). Yields the ``distributed.Client`` (or None)."""
    global _on_cluster
    if address is None:
        yield None
        return
    try:
        from distributed import Client, LocalCluster
        from joblib import parallel_config
    except ImportError:
        raise SettingsError(f"executor={address!r} needs Dask: pip install 'tvgd[cluster]'") from None
    local = re.fullmatch(r"local:(\d+)", str(address))
    if not local and not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+", str(address)):
        raise SettingsError(f"executor must be a Dask scheduler address (tcp://host:8786) or local:N, got {address!r}")
    if local and int(local.group(1)) < 1:
        raise SettingsError(f"executor=local:N needs at least one worker process, got {address!r}")
    target = LocalCluster(n_workers=int(local.group(1)), threads_per_worker=1, processes=True,
                          dashboard_address=None) if local else nullcontext(str(address))
    with target as where, _connect(Client, where, address) as client, parallel_config(backend="dask"):
        log.info("running on the Dask cluster at %s (%d worker threads)", client.scheduler.address,
                 sum(client.nthreads().values()))
        before, _on_cluster = _on_cluster, True
        try:
            yield client
        finally:
            _on_cluster = before


def _connect(client_cls, where, address):
    """A Dask client, or one line within ``CONNECT_TIMEOUT_S`` when no scheduler answers."""
    try:
        return client_cls(where, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as e:
        raise SettingsError(f"executor={address!r}: no Dask scheduler answered within {CONNECT_TIMEOUT_S} s "
                            f"({type(e).__name__}); start one with `dask scheduler` or check the address") from None


def shard_slice(n: int, shard: str | None) -> slice:
    """``"i/n"``: the i-th of n contiguous parts (0-based), for builds spread over machines."""
    parts = parse_shard(shard)
    if parts is None:
        return slice(0, n)
    i, k = parts
    return slice(i * n // k, (i + 1) * n // k)


def build_in_chunks(out, settings: dict, n_items: int, chunk: int, simulate: Callable, join: Callable,
                    workers: int | None = None, shard: str | None = None, progress: bool = True,
                    unit: str = "chunk") -> Path | None:
    """A resumable, shardable build of ``n_items`` items into one file ``out``.

    The items are cut into chunks of ``chunk``; ``simulate((path, settings, indices))`` writes one
    chunk's ``.npz`` atomically under ``OUT.parts/``, in parallel processes. A chunk whose file
    exists (and reads) is done, so an interrupted build resumes; ``shard="i/n"`` builds only that
    part of the chunks (on another machine). The first run that finds every chunk calls
    ``join(chunk_paths, out)`` and removes the parts. ``settings`` (plain data) is recorded beside
    the parts, and parts made for another build are discarded (``resume_parts``). ``join`` writes
    an HDF5 file with ``settings`` as JSON in its ``settings`` attribute: an existing ``out`` is
    returned as it is when it holds the same settings, and refused otherwise. Returns ``out``, or
    None while chunks are missing.
    """
    out = Path(out)
    check_workers(workers)
    shard_slice(1, shard)                              # a bad shard is refused before any work
    check_output_file(out, ours=own_hdf5, kind="an HDF5 dataset with its build settings")
    with build_lock(out, shard):                       # one build per file (and shard) at a time
        if out.is_file():
            return _existing_output(out, settings)
        parts = out.with_name(out.name + ".parts")
        resume_parts(parts, {"settings": settings, "n_items": n_items, "chunk": chunk})
        chunks = [list(range(a, min(a + chunk, n_items))) for a in range(0, n_items, chunk)]
        paths = [parts / f"chunk_{c:05d}.npz" for c in range(len(chunks))]
        mine = range(len(chunks))[shard_slice(len(chunks), shard)]
        discard_damaged([paths[c] for c in mine], _readable_npz)
        todo = [(str(paths[c]), settings, chunks[c]) for c in mine if not paths[c].is_file()]
        for _ in ordered_map(simulate, todo, workers, desc=f"simulate {out.name}", unit=unit, progress=progress,
                             total=len(mine), done=len(mine) - len(todo)):
            pass
        missing = [p for p in paths if not p.is_file()]
        if missing:
            log.info("%d of %d chunks simulated; run the other shards (or without shard=) to finish %s",
                     len(paths) - len(missing), len(paths), out)
            return None
        join(paths, out)
        shutil.rmtree(parts)
        return out


def resume_parts(parts: Path, manifest: dict) -> None:
    """The one resume policy of the chunked builders, for their unfinished work. ``parts`` is
    reused when its ``manifest.json`` equals ``manifest`` (the settings and inputs of this build),
    after removing the temporaries of writes a killed run never finished. A ``parts`` folder made
    for another build cannot be used by this one: it is discarded, with a warning naming what
    differs. (A finished output made with other settings is never overwritten: the builders
    refuse it.)"""
    parts = Path(parts)
    manifest = json.loads(json.dumps(manifest))            # as it reads back from the file
    file = parts / "manifest.json"
    if file.is_file():
        try:
            old = json.loads(file.read_text())
        except ValueError:
            old = None
        if old == manifest:
            remove_stale_temporaries(parts)
            return
        why = [k for k in manifest if old.get(k) != manifest[k]] if isinstance(old, dict) else ["unreadable manifest"]
        log.warning("discarding %s: it was made with another %s; starting afresh", parts, ", ".join(why))
    elif parts.exists():
        log.warning("discarding %s: it has no manifest of the build it belongs to; starting afresh", parts)
    if parts.exists():
        shutil.rmtree(parts)
    parts.mkdir(parents=True)
    with atomic_path(file) as tmp:
        tmp.write_text(json.dumps(manifest, indent=1))


def _existing_output(out: Path, settings: dict) -> Path:
    """A finished ``out`` is reused only when it is a readable HDF5 file built with ``settings``."""
    import h5py
    try:
        with h5py.File(out, "r") as f:
            stored = json.loads(f.attrs.get("settings", "{}"))
    except (OSError, ValueError) as e:
        raise DataFormatError(out, f"exists but is not a readable HDF5 dataset (truncated? {type(e).__name__}); "
                                   "delete it to build it again, or choose another output file") from None
    if stored != json.loads(json.dumps(settings)):
        raise DataFormatError(out, "exists and was built with other settings; choose another output file")
    return out


def discard_damaged(chunk_files, readable: Callable[[Path], bool]) -> None:
    """Remove the chunk files that exist but do not read, so that they are built again. Chunks
    are written whole (``atomic_path``), so such a file was damaged outside the build."""
    for path in chunk_files:
        if path.is_file() and not readable(path):
            log.warning("%s is empty or unreadable (damaged outside the build: chunks are written whole); "
                        "building it again", path)
            path.unlink()


def _readable_npz(path: Path) -> bool:
    import zipfile

    import numpy as np
    try:
        with np.load(path, allow_pickle=False) as z:
            return len(z.files) > 0
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        return False


def check_output_file(out, setting: str = "out", ours: Callable[[Path], bool] | None = None,
                      kind: str = "a file") -> None:
    """An output file's path must not be a folder, and its folder must be writable. An existing
    file is replaced only where ``ours(path)`` says it is ``kind``, the command's own earlier
    output: a file it did not write (a user's CSV at ``out=``) is never overwritten."""
    out = Path(out)
    if out.exists() and not out.is_file():
        what = " (it is a folder)" if out.is_dir() else ""
        raise DataFormatError(out, f"exists and is not a file{what}; {setting}= names the file to write")
    if out.is_file() and ours is not None and not ours(out):
        raise DataFormatError(out, f"exists and is not {kind}, which this command writes; it is never replaced: "
                                   f"move it, or name another file with {setting}=")
    if not out.exists():
        check_writable(out.parent, setting)


def is_hdf5_with(path: Path, attribute: str, value: str | None = None) -> bool:
    """Whether ``path`` is an HDF5 file whose root has ``attribute`` (equal to ``value`` if given):
    how a builder recognises its own earlier output."""
    import h5py
    try:
        if not h5py.is_hdf5(path):
            return False
        with h5py.File(path, "r") as f:
            return attribute in f.attrs and (value is None or f.attrs[attribute] == value)
    except OSError:
        return False


def own_hdf5(path: Path) -> bool:
    """A dataset a chunked builder writes (``join``): HDF5 with its ``settings`` attribute."""
    return is_hdf5_with(path, "settings")


def check_output_folder(out, setting: str = "out", marker: str = "sim_settings.json") -> None:
    """A folder builder's output: a new or empty folder, or one it built before (``marker`` in
    it, which it resumes). A file there, or a folder of other files, is refused: it is not the
    builder's, and nothing of it is replaced."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DataFormatError(out, f"exists and is a file; {setting}= names the folder to build")
    if out.is_dir() and not (out / marker).is_file() and any(out.iterdir()):
        raise DataFormatError(out, f"is a folder of other files (no {marker}: this command did not build it); "
                                   f"name a new or empty folder with {setting}=")


def check_writable(folder, setting: str) -> None:
    """Refuse, before any work, an output folder that cannot be created or written (a read-only
    disk, a file in the way): the setting's name and the folder are in the message."""
    import tempfile
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise SettingsError(f"{setting}: cannot write to the folder {folder} "
                            f"({e.strerror or type(e).__name__})") from None
