"""
Chunks of work on a dask.distributed cluster: a LocalCluster by default, or ``scheduler`` ADDRESS.

Used by ``gear-twin sweep --scheduler/--workers``, ``gear-twin map`` and ``gear-twin calibrate``.
Each task is one chunk (a list of points or candidates); a worker runs the core in a single
numba thread (the cluster provides the parallelism). On a real cluster gear_twin must be
installed on the workers (same version).
"""

from functools import partial
import os


def _single_threaded(fn, chunk):
    import numba
    numba.set_num_threads(1)
    return fn(chunk)


def chunked(items, size):
    """Split a list into consecutive chunks of at most ``size`` items."""
    size = max(int(size), 1)
    return [items[i:i + size] for i in range(0, len(items), size)]


def run_chunks(fn, chunks, scheduler=None, workers=None):
    """
    Run ``fn(chunk)`` for every chunk; yield ``(index, result)`` as tasks complete.

    ``scheduler``: address of a running dask scheduler; else a LocalCluster with ``workers``
    single-threaded worker processes (default: the number of CPUs).
    """
    from dask.distributed import Client, LocalCluster, as_completed
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers or os.cpu_count(), threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        futures = {client.submit(_single_threaded, fn, chunk, pure=False): i
                   for i, chunk in enumerate(chunks)}
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def distributed_sweep(base, name, values, settings, scheduler=None, workers=None,
                      progress=None):
    """
    Analyse a fresh-start sweep of ``name`` over ``values`` in chunks on a dask cluster.

    Returns the results in the order of ``values``; ``progress(fraction)`` after each chunk.
    Continuation sweeps are sequential and stay in ``core.study.sweep``.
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
