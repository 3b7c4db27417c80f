"""Where a sweep's training tasks run: a local process pool or a Ray cluster.

A backend is a function ``(tasks, workers, threads, address, done)`` that runs every task with
``execute.execute_task`` and calls ``done(results)`` once per task as it finishes (in the
calling process, in any order). A worker that dies fails only its task's unfinished runs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any

from mimic.errors import MimicError
from mimic.evaluation.sweep.execute import execute_task, set_threads, task_failure
from mimic.evaluation.sweep.records import RunRecord

Done = Callable[[list[RunRecord]], None]
Backend = Callable[[Sequence[dict[str, Any]], int, int, str | None, Done], None]


def cpu_count() -> int:
    """CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def plan_resources(workers: int | None, threads: int | None = None) -> tuple[int, int]:
    """(workers, torch threads per worker) with workers × threads ≤ cores.

    Default: one single-threaded worker per core. Small policies gain little from intra-op
    threads, so parallel runs use the cores better than threads inside one run (see the README).
    """
    cores = cpu_count()
    if workers is None:
        threads = threads or 1
        workers = max(1, cores // threads)
    workers = max(1, workers)
    if threads is None:
        threads = max(1, cores // workers)
    return workers, max(1, threads)


def die_with_parent(parent: int) -> None:
    """Make this (worker) process end when ``parent`` does, however it ends (SIGKILL too):
    the kernel's parent-death signal on Linux, and a thread that watches the parent's PID
    (every other system, and a parent gone before the signal was set)."""
    import signal
    import threading
    import time

    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(WATCH_PARENT_S)

    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=watch, name="mimic-parent-watch", daemon=True).start()


PR_SET_PDEATHSIG = 1
#: Seconds between a worker's checks that its sweep is still alive.
WATCH_PARENT_S = 1.0


def _init_worker(threads: int, parent: int | None = None) -> None:
    if parent is not None:
        die_with_parent(parent)
    set_threads(threads)


def run_local(
    tasks: Sequence[dict[str, Any]],
    workers: int,
    threads: int,
    address: str | None,
    done: Done,
) -> None:
    """Process pool of ``workers`` spawned processes (torch threads set per worker); in this
    process when ``workers`` is 1 (no start-up cost). ``address`` is unused."""
    if workers <= 1:
        for task in tasks:
            done(execute_task(task))
        return
    ctx = get_context("spawn")  # fresh interpreters: no forked torch thread pools
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(threads, os.getpid()),  # workers die with the sweep (SIGKILL, SIGTERM)
    ) as pool:
        futures = {pool.submit(execute_task, t): t for t in tasks}
        try:
            for fut in as_completed(futures):
                try:
                    done(fut.result())
                except Exception as exc:  # a worker died (e.g. out of memory)
                    done(task_failure(futures[fut], exc))
        except KeyboardInterrupt:  # drop the queued tasks instead of waiting for all of them
            _stop_workers(pool)  # and the running ones (a SIGTERM reached only this process)
            pool.shutdown(wait=False, cancel_futures=True)  # (forgets the workers: after)
            raise


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes (their running tasks are lost, as on Ctrl-C),
    so that leaving the pool does not wait for them: ``terminate_workers`` where Python has it
    (3.14), else each worker process of the pool (``_processes``, the executor's own table)."""
    stop = getattr(pool, "terminate_workers", None)
    if stop is not None:
        stop()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()


#: What to set when a Ray cluster refuses this client's authentication (docs/sweeps.md).
TOKEN_HELP = (
    "the cluster refused this client's authentication (no token, another token, or another "
    "RAY_AUTH_MODE): set RAY_AUTH_TOKEN to the cluster's token or RAY_AUTH_TOKEN_PATH to a file "
    "holding it (`ray get-auth-token` on the head node prints it), or RAY_AUTH_MODE=disabled "
    "for a cluster started with RAY_AUTH_MODE=disabled"
)


def check_ray_token_source() -> None:
    """MimicError when RAY_AUTH_TOKEN_PATH names a file that cannot be read or is empty (Ray
    itself aborts the process on such a file instead of raising)."""
    if os.environ.get("RAY_AUTH_TOKEN"):
        return  # Ray prefers the token itself to the file
    path = os.environ.get("RAY_AUTH_TOKEN_PATH")
    if not path:
        return
    try:
        with open(path, "rb") as fh:
            token = fh.read(1 << 16).strip()
    except OSError as exc:
        raise MimicError(
            f"RAY_AUTH_TOKEN_PATH={path}: cannot read the Ray token file ({exc.strerror})"
        ) from None
    if not token:
        raise MimicError(f"RAY_AUTH_TOKEN_PATH={path}: the Ray token file is empty")


def run_ray(
    tasks: Sequence[dict[str, Any]],
    workers: int,
    threads: int,
    address: str | None,
    done: Done,
) -> None:
    """Submit every task to Ray as a remote ``execute_task`` needing ``threads`` CPUs.

    ``address``: a running cluster (``ray start --head`` prints it); None: RAY_ADDRESS, else a
    Ray instance started here with ``workers × threads`` CPUs. A cluster with token
    authentication takes its token from Ray's own sources: RAY_AUTH_TOKEN, the file
    RAY_AUTH_TOKEN_PATH names, else ``~/.ray/auth_token``; a refused client is one MimicError
    naming them (:data:`TOKEN_HELP`). Every node must import the same
    mimic and see the dataset and output folders at the same paths (see docs/sweeps.md).
    """
    try:
        import ray
    except ImportError:
        raise MimicError(
            "the ray backend needs Ray: pip install 'mimic[ray]' (or use --backend local)"
        ) from None
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"address": address, "log_to_driver": False}
        if address is None and not os.environ.get("RAY_ADDRESS"):
            kwargs.update(num_cpus=workers * threads, include_dashboard=False)
        where = address or os.environ.get("RAY_ADDRESS") or "local"
        check_ray_token_source()
        try:
            ray.init(**kwargs)
        except ray.exceptions.AuthenticationError:
            raise MimicError(f"cannot reach Ray at {where}: {TOKEN_HELP}") from None
        except (ConnectionError, RuntimeError, ValueError) as exc:
            reason = " ".join(str(exc).split())  # one line
            raise MimicError(f"cannot start or reach Ray at {where}: {reason}") from None
    try:
        remote = ray.remote(num_cpus=threads, max_retries=0)(execute_task)
        refs = {remote.remote(t): t for t in tasks}
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            for ref in ready:
                try:
                    done(ray.get(ref))
                except Exception as exc:  # worker crash, lost node
                    done(task_failure(refs[ref], exc))
    finally:
        if started_here:
            ray.shutdown()


#: Backend name -> function (``mimic sweep --backend NAME``).
BACKENDS: dict[str, Backend] = {"local": run_local, "ray": run_ray}
