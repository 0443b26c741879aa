"""Work spread over processes, for the dataset builders and converters.

``ordered_map`` runs a function over tasks on ``workers`` processes (joblib's loky backend: fresh
interpreters, reused between tasks, started lazily) and yields the results in task order, so
that what a builder writes never depends on how many workers ran it. One worker runs in this
process. A worker whose parent dies (``kill -9``, out of memory) exits within a second instead of
finishing its queue for nobody.

``shard_slice`` cuts a task list into contiguous parts for builds spread over machines.
"""

from __future__ import annotations

import os
import re
import threading
import time
from typing import Callable, Iterable, Iterator

from tqdm.auto import tqdm

_watching = False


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
    tasks = list(tasks)
    workers = min(workers or os.cpu_count() or 1, max(len(tasks), 1))
    sizes = [size(t) if size else 1 for t in tasks]
    bar = tqdm(total=total if total is not None else done + sum(sizes), initial=done, desc=desc, unit=unit,
               disable=not progress)
    if workers > 1:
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


def shard_slice(n: int, shard: str | None) -> slice:
    """``"i/n"``: the i-th of n contiguous parts (0-based), for builds spread over machines."""
    if shard is None:
        return slice(0, n)
    m = re.fullmatch(r"(\d+)/(\d+)", str(shard))
    if not m or not 0 <= int(m.group(1)) < int(m.group(2)):
        raise ValueError(f"shard must look like 'i/n' with 0 <= i < n, got {shard!r}")
    i, k = int(m.group(1)), int(m.group(2))
    return slice(i * n // k, (i + 1) * n // k)
