"""Executors: map a function, or :func:`fbwhq.batch.grade_many`, over items in chunks on any executor.

``sweep(func, items, executor)`` runs on a local process pool (default), any
``concurrent.futures.Executor`` (threads, processes, ``client.get_executor()``) or a Dask
``Client``; ``grade_sweep(A, speed, executor=...)`` grades a stack in chunks and joins the parts
into one :class:`fbwhq.batch.GradeManyResult`. See ``docs/batch.md``.

``process_pool(workers)`` is the local process pool of the report campaign (designs and pages): its workers
run numpy's and scipy's BLAS on one thread each (:func:`single_threaded_worker`; the workers already fill the
cores) and are terminated, not waited for, when the block is left by an error, Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import math
import os
import sys

import numpy as np

from .batch import GradeManyResult, grade_many, track_modes

__all__ = ["sweep", "grade_sweep", "grade_parallel", "PARALLEL_MIN", "process_pool", "terminate_pool", "blas_threads",
           "single_threaded_worker"]

#: :func:`grade_parallel` splits a stack over processes only from this many models per worker: below
#: it, starting the workers and sending the arrays costs more than the second core gains.
PARALLEL_MIN = 50_000


def _run_chunk(func, chunk, batched):
    return func(chunk) if batched else [func(x) for x in chunk]


def _chunks(items, chunksize):
    if not hasattr(items, "__getitem__") or not hasattr(items, "__len__"):
        items = list(items)
    return [items[i:i + chunksize] for i in range(0, len(items), chunksize)]


def _is_dask_client(ex) -> bool:
    return (not isinstance(ex, concurrent.futures.Executor) and hasattr(ex, "gather") and hasattr(ex, "map")
            and hasattr(ex, "scheduler_info"))


def sweep(func, items, executor=None, chunksize=None, *, batched=False) -> list:
    """Map a picklable function over items, in chunks, on an executor; results in input order.

    Parameters
    ----------
    func : callable
        Picklable (a module-level function or a ``functools.partial`` of one) for process and
        Dask executors.
    items : sequence or iterable
        Sliced into chunks of ``chunksize`` (a numpy array is sliced, not copied item by item).
    executor : concurrent.futures.Executor, dask.distributed.Client, or None
        None: a local ``ProcessPoolExecutor`` (created and shut down here). Any
        ``concurrent.futures.Executor`` (threads, processes, ``client.get_executor()``), or a Dask
        ``Client`` (its ``map``/``gather`` are used).
    chunksize : int, optional
        Items per task. Default: about four chunks per worker.
    batched : bool
        False: ``func(item)`` per item, returns the list of results. True: ``func(chunk)`` per
        chunk, returns the list of chunk results (e.g. :class:`GradeManyResult`).

    Returns
    -------
    list
    """
    n = len(items) if hasattr(items, "__len__") else None
    if n is None:
        items = list(items)
        n = len(items)
    if n == 0:
        return []
    if chunksize is None:
        workers = os.cpu_count() or 1
        chunksize = max(1, math.ceil(n / (4 * workers)))
    chunks = _chunks(items, int(chunksize))
    own = executor is None
    if own:
        executor = concurrent.futures.ProcessPoolExecutor(max_workers=min(os.cpu_count() or 1, len(chunks)))
    try:
        if _is_dask_client(executor):
            futs = executor.map(_run_chunk, [func] * len(chunks), chunks, [batched] * len(chunks), pure=False)
            parts = executor.gather(futs)
        else:
            futs = [executor.submit(_run_chunk, func, ch, batched) for ch in chunks]
            parts = [f.result() for f in futs]
    finally:
        if own:
            executor.shutdown()
    if batched:
        return list(parts)
    return [x for part in parts for x in part]


def _grade_chunk(chunk, **kw):
    A, speed = chunk
    return grade_many(A, speed, **kw)


class _Paired:
    """(A, speed) sliced together, so chunks carry their speeds."""

    def __init__(self, A, speed):
        self.A, self.speed = A, speed

    def __len__(self):
        return len(self.A)

    def __getitem__(self, s):
        return (self.A[s], self.speed[s])


def grade_sweep(A, speed, *, executor=None, chunksize=None, **kwargs) -> GradeManyResult:
    """:func:`grade_many` in chunks on an executor (see :func:`sweep`), joined into one result.

    ``track=True`` is applied after joining, over the whole stack.
    """
    A = np.asarray(A, dtype=float)
    N = A.shape[0]
    spd = np.full(N, np.nan) if speed is None else np.broadcast_to(np.asarray(speed, dtype=float), (N,)).copy()
    track = kwargs.pop("track", False)
    reference = kwargs.pop("reference", 0)
    func = functools.partial(_grade_chunk, **kwargs)
    parts = sweep(func, _Paired(A, spd), executor=executor, chunksize=chunksize, batched=True)
    res = GradeManyResult.concatenate(parts)
    return track_modes(res, reference=reference) if track else res


def grade_parallel(A, speed=None, *, workers=None, min_per_worker=None, **kwargs) -> GradeManyResult:
    """:func:`grade_many` on all cores when the stack is large, in this process otherwise.

    The stack is split over ``workers`` (default ``os.cpu_count()``) processes of a local pool
    only when every worker gets at least ``min_per_worker`` (default :data:`PARALLEL_MIN`) models;
    the chunks are joined into one result, identical to ``grade_many(A, speed, **kwargs)``.
    """
    A = np.asarray(A, dtype=float)
    N = A.shape[0] if A.ndim == 3 else 1
    workers = int(workers or os.cpu_count() or 1)
    per = PARALLEL_MIN if min_per_worker is None else int(min_per_worker)
    n_workers = max(1, min(workers, N // max(per, 1)))
    if n_workers < 2:
        return grade_many(A, speed, **kwargs)
    import multiprocessing

    try:
        ctx = multiprocessing.get_context("fork")  # no re-import of numpy/fbwhq in the workers
    except ValueError:
        ctx = None
    with concurrent.futures.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx) as ex:
        return grade_sweep(A, speed, executor=ex, chunksize=math.ceil(N / n_workers), **kwargs)


# --------------------------------------------------------------------------- pools of the report campaign

#: (set, get) symbol pairs of OpenBLAS builds: plain, and the prefixed ones numpy (64-bit integers) and
#: scipy ship (``scipy_openblas``).
_OPENBLAS_SYMBOLS = (("openblas_set_num_threads", "openblas_get_num_threads"),
                     ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
                     ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
                     ("openblas_set_num_threads64_", "openblas_get_num_threads64_"))
#: Read by BLAS / OpenMP libraries when they are loaded (a library a worker loads later starts with one thread).
_THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _openblas_libraries() -> list:
    """``(path, set_num_threads, get_num_threads)`` of each OpenBLAS loaded in this process (Linux, from
    ``/proc/self/maps``); [] where that cannot be read."""
    if not sys.platform.startswith("linux"):
        return []
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({line.split(None, 5)[5].strip() for line in fh
                            if line.count(" ") >= 5 and "openblas" in line.rsplit("/", 1)[-1].lower()})
    except (OSError, IndexError):
        return []
    import ctypes  # noqa: PLC0415

    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)   # already loaded: the same library, its count of users raised
        except OSError:
            continue
        for set_name, get_name in _OPENBLAS_SYMBOLS:
            setter, getter = getattr(lib, set_name, None), getattr(lib, get_name, None)
            if setter is not None and getter is not None:
                setter.argtypes, setter.restype, getter.argtypes, getter.restype = [ctypes.c_int], None, [], ctypes.c_int
                out.append((path, setter, getter))
                break
    return out


@contextlib.contextmanager
def blas_threads(n: int):
    """Within the block, every loaded OpenBLAS (numpy's, scipy's, a solver's) uses ``n`` threads; the
    earlier counts are restored after it. Where none is found (another BLAS, another system) nothing changes.

    Why (issue 16): OpenBLAS threads wait for work by spinning; with one busy process per core, a second
    BLAS thread per process only takes CPU time from the other processes (the results are the same: the
    18 campaign designs, compared in ``tests/test_report_schedule.py``).
    """
    libs = _openblas_libraries()
    before = []
    for path, setter, getter in libs:
        before.append((setter, int(getter())))
        setter(int(n))
    try:
        yield [path for path, _, _ in libs]
    finally:
        for setter, k in before:
            setter(k)


def single_threaded_worker() -> None:
    """Process-pool initializer: numpy's and scipy's BLAS on one thread in this worker (the loaded libraries
    now, and via ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS`` / ``MKL_NUM_THREADS`` the ones loaded later)."""
    for name in _THREAD_ENV:
        os.environ[name] = "1"
    for _path, setter, _getter in _openblas_libraries():
        setter(1)


def terminate_pool(ex) -> None:
    """Stop a ``ProcessPoolExecutor`` now: queued work cancelled, its worker processes terminated (SIGTERM,
    then SIGKILL after 2 s) and reaped, so none keeps working for a caller that is gone."""
    procs = list((getattr(ex, "_processes", None) or {}).values())   # (shutdown forgets them)
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except (OSError, AttributeError, ValueError):
            pass
    for p in procs:
        try:
            p.join(2.0)
            if p.is_alive():
                p.kill()
                p.join(2.0)
        except (OSError, AttributeError, ValueError, AssertionError):
            pass


@contextlib.contextmanager
def process_pool(workers: int, *, initializer=single_threaded_worker, initargs=()):
    """A local ``ProcessPoolExecutor`` of ``workers`` processes for the block.

    Left normally: shut down, waiting for the submitted work. Left by an exception (an error, Ctrl-C,
    SIGTERM turned into an exception): :func:`terminate_pool`, then the exception goes on. ``initializer``
    runs in each worker first (default :func:`single_threaded_worker`; None: nothing).

    On Linux the workers are forked: a thread pool that a native library started in this process before
    (not OpenBLAS's, which handles a fork) is copied without its threads. fbwhq's own solves start none
    (Clarabel on one thread, :mod:`fbwhq.synthesis._solvers`); a script that ran Clarabel itself on its
    default threads (``max_threads=0``) before should design with ``workers=1``.
    """
    ex = concurrent.futures.ProcessPoolExecutor(max_workers=int(workers), initializer=initializer, initargs=initargs)
    try:
        yield ex
    except BaseException:
        terminate_pool(ex)
        raise
    ex.shutdown(wait=True)
