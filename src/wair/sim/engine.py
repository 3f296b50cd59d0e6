"""Where batches of independent runs are computed: here, or on Dask distributed (``Engine``).

One code path for every cluster: a ``distributed.Client`` to the scheduler at ``scheduler``
(an existing cluster: ``dask scheduler`` and ``dask worker ADDRESS`` on its machines, each
with wair installed), or, without one, to a ``LocalCluster`` of ``workers`` processes on this
machine (one thread each, default one per core; its dashboard on a free local port), started for the batch and
closed after it. ``workers=1`` without a scheduler runs the batch here, in this process, one
run after the other. Runs are submitted a window at a time (a few per worker thread), so a
batch of a million runs does not flood the scheduler; results come back as they finish. Tasks
run in the workers' processes (no solver state is shared) and die with them; the local
cluster's workers end when this process ends, however it ends (Dask's nanny watches its
parent), and closing the client releases what it asked of a shared scheduler.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator, Sequence

#: Runs in flight per worker thread: enough to keep a worker busy while its results travel.
WINDOW_PER_THREAD = 4
#: How long (s) to wait for a scheduler given by address before giving up.
CONNECT_TIMEOUT_S = 10.0


class SchedulerUnreachable(OSError):
    """The scheduler at the address given does not answer."""


class Engine:
    """A context manager: ``with Engine(workers, scheduler) as engine:`` then
    ``engine.results(fn, arguments)`` (module docstring); ``start`` connects ahead of the
    ``with`` (once). ValueError for ``workers`` not an integer >= 1 or None, for both a scheduler
    and workers, or a scheduler that is not a non-empty address; ``SchedulerUnreachable`` (naming
    the address) for a scheduler that cannot be reached."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None) -> None:
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise ValueError(f"workers: expected an integer >= 1 or None, got {workers!r}")
        if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
            raise ValueError(f"scheduler: expected an address such as tcp://host:8786, got {scheduler!r}")
        if scheduler is not None and workers is not None:
            raise ValueError(
                "workers: a cluster at a scheduler's address has its own workers; give one of the two"
            )
        self.scheduler = scheduler
        self.workers = workers or os.cpu_count() or 1
        self.here = scheduler is None and self.workers == 1
        self._client = self._cluster = None

    def __enter__(self) -> Engine:
        return self.start()

    def start(self) -> Engine:
        """Start the local cluster or connect to the scheduler (nothing if done, or here)."""
        if self.here or self._client is not None:
            return self
        from distributed import Client, LocalCluster

        try:
            if self.scheduler is None:
                self._cluster = LocalCluster(
                    n_workers=self.workers, threads_per_worker=1, processes=True,
                    dashboard_address=":0", silence_logs=logging.ERROR,
                )  # fmt: skip
                self._client = Client(self._cluster)
            else:
                self._client = Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
        except BaseException as e:
            self.__exit__(type(e), e, None)
            if isinstance(e, OSError | TimeoutError) and self.scheduler is not None:
                raise SchedulerUnreachable(f"cannot reach the scheduler at {self.scheduler}: {e}") from None
            raise
        return self

    def __exit__(self, kind, value, tb) -> None:
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        try:
            if client is not None:
                client.close()
        finally:
            if cluster is not None:
                cluster.close()

    @property
    def where(self) -> str:
        """Where the runs are computed, in words."""
        if self.here:
            return "here (1 worker)"
        if self.scheduler is not None:
            return f"the cluster at {self.scheduler}"
        return f"a local Dask cluster of {self.workers} workers"

    def results(self, fn: Callable, arguments: Sequence[tuple]) -> Iterator[tuple[int, object]]:
        """(i, ``fn(*arguments[i])``) for every i, in the order the runs finish (here: in order).
        A run's exception is raised here, and the runs not yet finished are dropped."""
        if self.here:
            for i, args in enumerate(arguments):
                yield i, fn(*args)
            return
        from distributed import as_completed

        client = self._client
        threads = sum(client.nthreads().values()) or self.workers
        window = max(2, WINDOW_PER_THREAD * threads)
        pending = iter(enumerate(arguments))
        index = {}

        def submit() -> object | None:
            item = next(pending, None)
            if item is None:
                return None
            future = client.submit(fn, *item[1], pure=False)
            index[future.key] = item[0]
            return future

        futures = [f for f in (submit() for _ in range(window)) if f is not None]
        queue = as_completed(futures)
        for future in queue:
            result = future.result()
            i = index.pop(future.key)
            future.release()
            more = submit()
            if more is not None:
                queue.add(more)
            yield i, result
