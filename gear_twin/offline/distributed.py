"""
Chunks of work on a dask.distributed cluster: a LocalCluster by default, or ``scheduler`` ADDRESS.

Used by ``gear-twin sweep --scheduler/--workers``, ``gear-twin map`` and ``gear-twin calibrate``.
Each task is one chunk (a list of points or candidates); a worker runs the core in a single
numba thread (the cluster provides the parallelism). On a real cluster gear_twin must be
installed on the workers (same version).

Task timings (``RunTiming``): each task measures its own wall time on its worker, so the work of
a run can be projected onto a cluster of W workers (``projected_seconds``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
import os
import time
from typing import (TYPE_CHECKING, Any, Callable, Iterable, Iterator, Optional, Sequence,
                    TypeVar)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..core.params import GearParams
    from ..core.study import PointResult, StudySettings

    T = TypeVar('T')
    R = TypeVar('R')


def _single_threaded(fn, chunk):
    import numba
    numba.set_num_threads(1)
    return fn(chunk)


def _timed(fn, chunk):
    """Run ``fn(chunk)`` single-threaded; return (result, seconds, worker address)."""
    start = time.perf_counter()
    result = _single_threaded(fn, chunk)
    seconds = time.perf_counter() - start
    try:
        from dask.distributed import get_worker
        worker = get_worker().address
    except (ImportError, ValueError):
        worker = f'pid {os.getpid()}'
    return result, seconds, worker


def chunked(items: Sequence[T], size: int) -> list[Sequence[T]]:
    """
    Split a list into consecutive chunks of at most ``size`` items (at least 1).

    Examples
    --------
    >>> chunked([1, 2, 3, 4, 5], 2)
    [[1, 2], [3, 4], [5]]

    """
    size = max(int(size), 1)
    return [items[i:i + size] for i in range(0, len(items), size)]


def projected_seconds(task_seconds: Iterable[float], workers: int) -> float:
    """
    Return the projected wall time (s) of tasks of the given durations (s) on ``workers`` workers.

    Model: ``sum(task_seconds) / W + max(task_seconds)``, Graham's bound for any greedy list
    schedule (a free worker takes the next task): the makespan is at most
    ``sum / W + (1 - 1/W) max`` (R. L. Graham, SIAM J. Appl. Math. 17 (1969) 416-429), rounded
    up to ``+ max``. It counts task time only: no scheduler overhead, no cluster start-up, no
    data transfer, and workers as fast as the ones measured. 0 for no tasks.
    """
    seconds = [float(s) for s in task_seconds]
    if int(workers) != workers or workers < 1:
        raise ValueError(f'workers must be an integer >= 1, got {workers!r}')
    if not seconds:
        return 0.0
    if min(seconds) < 0:
        raise ValueError('task times must be >= 0')
    return sum(seconds) / int(workers) + max(seconds)


@dataclass
class RunTiming:
    """Wall times of one ``run_chunks`` call: the whole run, the cluster start and every task."""

    wall_s: float = float('nan')          # from the call to the last result, start-up included
    startup_s: float = float('nan')       # until the client was connected
    workers: int = 0                      # workers of the cluster when the tasks were submitted
    task_s: list[float] = field(default_factory=list)  # per task (chunk order), on its worker
    task_workers: list[str] = field(default_factory=list)  # the worker that ran each task

    def projected_seconds(self, workers: int) -> float:
        """Return the projected wall time (s) of these tasks on ``workers`` workers."""
        return projected_seconds(self.task_s, workers)

    def summary(self, project: Iterable[int] = (2, 8, 32, 128)) -> dict[str, Any]:
        """Return the timing as a JSON-ready dict, with projections for each W in ``project``."""
        busy = {}
        for w, s in zip(self.task_workers, self.task_s):
            busy[w] = busy.get(w, 0.0) + s
        return {'wall_s': self.wall_s, 'startup_s': self.startup_s, 'workers': self.workers,
                'tasks': len(self.task_s), 'task_s_sum': float(sum(self.task_s)),
                'task_s_max': float(max(self.task_s, default=0.0)),
                'task_s_min': float(min(self.task_s, default=0.0)),
                'worker_busy_s': busy,
                'projection_model': 'sum(task_s) / W + max(task_s) (Graham bound for greedy '
                                    'list scheduling; task time only)',
                'projected_s': {str(int(w)): self.projected_seconds(w) for w in project}}


def run_chunks(fn: Callable[[T], R], chunks: Sequence[T], scheduler: Optional[str] = None,
               workers: Optional[int] = None,
               timing: Optional[RunTiming] = None) -> Iterator[tuple[int, R]]:
    """
    Run ``fn(chunk)`` for every chunk; yield ``(index, result)`` as tasks complete.

    Parameters
    ----------
    fn : callable
        Run on a worker, single-threaded, once per chunk.
    chunks : sequence
        The chunks (e.g. from ``chunked``).
    scheduler : str, optional
        Address of a running dask scheduler; else a LocalCluster.
    workers : int, optional
        The LocalCluster's single-threaded worker processes (default: the number of CPUs).
    timing : RunTiming, optional
        Filled with the wall time of the run (s; set when the last result has been yielded),
        the start-up time and every task's own wall time and worker.

    Yields
    ------
    index : int
        The chunk's index in ``chunks``.
    result
        ``fn(chunk)``.

    """
    from dask.distributed import Client, LocalCluster, as_completed
    start = time.perf_counter()
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers or os.cpu_count(), threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        if timing is not None:
            timing.startup_s = time.perf_counter() - start
            timing.workers = len(client.scheduler_info().get('workers', {}))
            timing.task_s = [float('nan')] * len(chunks)
            timing.task_workers = [''] * len(chunks)
        futures = {client.submit(_timed, fn, chunk, pure=False): i
                   for i, chunk in enumerate(chunks)}
        for future in as_completed(futures):
            i = futures[future]
            result, seconds, worker = future.result()
            if timing is not None:
                timing.task_s[i], timing.task_workers[i] = seconds, worker
            yield i, result
        if timing is not None:
            timing.wall_s = time.perf_counter() - start
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def distributed_sweep(base: GearParams, name: str, values: ArrayLike, settings: StudySettings,
                      scheduler: Optional[str] = None, workers: Optional[int] = None,
                      progress: Optional[Callable[[float], object]] = None
                      ) -> list[PointResult]:
    """
    Analyse a fresh-start sweep of ``name`` over ``values`` in chunks on a dask cluster.

    Continuation sweeps are sequential and stay in ``core.study.sweep``.

    Parameters
    ----------
    base : GearParams
        The other parameters.
    name : str
        The swept parameter (nondimensional).
    values : array_like, shape (n,)
        Its values.
    settings : StudySettings
        Run lengths, in forcing periods.
    scheduler, workers
        As in ``run_chunks``.
    progress : callable, optional
        Called with the fraction of the points done after each chunk.

    Returns
    -------
    list of PointResult
        In the order of ``values``.

    """
    from ..core.study import analyse_points
    params = [base.with_changes(**{name: float(v)}) for v in values]
    chunks = chunked(params, max(len(params) // (4 * (workers or os.cpu_count())), 1))
    parts = [None] * len(chunks)
    for i, res in run_chunks(partial(analyse_points, settings=settings), chunks, scheduler,
                             workers):
        parts[i] = res
        if progress:
            progress(len(res) / len(params))
    return [r for part in parts for r in part]
