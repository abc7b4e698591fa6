"""Where evaluation episodes run: in this process, in a process pool that survives a dying
worker, or on Ray. Each backend yields :class:`~policies.evaluation.records.EpisodeResult`s as
they finish."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import shutil
import socket
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from policies.evaluation.records import EpisodeResult, EpisodeTask, failed_record
from policies.usage import UsageError

Runner = Callable[[EpisodeTask], EpisodeResult]  # runs one episode (picklable, module-level)


def _run_isolated(task: EpisodeTask, runner: Runner) -> EpisodeResult:
    """Run ``task`` in a process of its own; a crash becomes a ``crashed`` record."""
    ctx = multiprocessing.get_context("forkserver")
    receiver, sender = ctx.Pipe(duplex=False)
    process = ctx.Process(target=_isolated_entry, args=(task, sender, runner), daemon=True)
    process.start()
    sender.close()
    try:
        result = receiver.recv()
    except EOFError:
        result = None
    process.join()
    if result is None:
        reason = f"worker process died (exit code {process.exitcode})"
        return EpisodeResult(failed_record(task, "crashed", reason))
    return result


def _isolated_entry(task: EpisodeTask, sender: Any, runner: Runner) -> None:
    sender.send(runner(task))
    sender.close()


_WATCHDOG_PERIOD = 1.0  # s between a pool worker's checks that the evaluating process lives


def _worker_init(parent_pid: int) -> None:
    """Pool worker start-up: exit when the evaluating process is gone (killed, say), instead of
    waiting forever for work that will not come."""

    def watch() -> None:
        while True:
            time.sleep(_WATCHDOG_PERIOD)
            try:
                os.kill(parent_pid, 0)
            except ProcessLookupError:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def serial(tasks: list[EpisodeTask], runner: Runner) -> Iterator[EpisodeResult]:
    """Run the episodes one after the other in this process."""
    for task in tasks:
        yield runner(task)


def _run_marked(runner: Runner, task: EpisodeTask) -> EpisodeResult:
    """``runner(task)`` in a pool worker, after marking the task as started (whatever the
    runner), so that a worker dying in it is attributed to it."""
    if task.marker_dir is not None:
        Path(task.marker_dir, task.key.replace(":", "_")).touch()
    return runner(task)


def processes(
    tasks: list[EpisodeTask], workers: int, out: Path, runner: Runner
) -> Iterator[EpisodeResult]:
    """A process pool (forkserver); when a worker dies, the episodes it may have been running
    (marked in ``out/.running``) are retried each in a process of its own, the others are
    resubmitted to a fresh pool."""
    marker_dir = out / ".running"
    pending = list(tasks)
    while pending:
        shutil.rmtree(marker_dir, ignore_errors=True)
        marker_dir.mkdir(parents=True)
        marked = [dataclasses.replace(t, marker_dir=str(marker_dir)) for t in pending]
        broken: list[EpisodeTask] = []
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["policies.evaluation.episodes"])  # workers start with it
        with ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=_worker_init,
            initargs=(os.getpid(),),
        ) as pool:
            futures = {pool.submit(_run_marked, runner, t): t for t in marked}
            remaining = set(futures)
            while remaining:
                done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for future in done:
                    try:
                        yield future.result()
                    except BrokenProcessPool:
                        broken.append(futures[future])
        started = {p.name for p in marker_dir.iterdir()}
        shutil.rmtree(marker_dir, ignore_errors=True)
        suspects = [t for t in broken if t.key.replace(":", "_") in started]
        if broken and not suspects:  # died before any marked itself: isolate all, so it ends
            suspects = broken
        pending = [dataclasses.replace(t, marker_dir=None) for t in broken if t not in suspects]
        for task in suspects:
            yield _run_isolated(dataclasses.replace(task, marker_dir=None), runner)


def _call(runner: Runner, task: EpisodeTask) -> EpisodeResult:
    """``runner(task)``: a plain function for Ray (which cannot decorate a partial)."""
    return runner(task)


_PROBE_TIMEOUT = 5.0  # s to open a TCP connection to a Ray cluster's address before ray.init


def _probe(address: str) -> None:
    """Fail fast, in one line, on a cluster address nothing answers at: ``ray.init`` itself
    retries an unreachable address for minutes, printing warnings."""
    hostport = address.removeprefix("ray://")
    host, _, port = hostport.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")  # [::1]:6379
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(
            f"--ray {address!r}: expected 'local', 'auto' or a cluster address HOST:PORT "
            "(or ray://HOST:PORT)"
        )
    try:
        socket.getaddrinfo(host, int(port), type=socket.SOCK_STREAM)
    except socket.gaierror as err:
        raise UsageError(f"--ray {address!r}: unknown host {host!r} ({err.strerror})") from None
    try:
        socket.create_connection((host, int(port)), timeout=_PROBE_TIMEOUT).close()
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise UsageError(f"--ray {address!r}: no Ray cluster answers there ({reason})") from None


def connect_ray(address: str, workers: int) -> None:
    """Start or join Ray (``"local"``, ``"auto"`` or a cluster address) before anything is
    written; :class:`~policies.usage.UsageError` in one line if that is impossible. The caller
    runs :func:`ray_backend` next and calls ``ray.shutdown()`` when done."""
    import ray

    if address not in ("local", "auto"):
        _probe(address)
    try:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        elif address == "auto":
            try:
                ray.init(address="auto", log_to_driver=False)
            except ConnectionError:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    except Exception as err:  # Ray raises ConnectionError, RuntimeError, ValueError, ...
        ray.shutdown()
        reason = str(err).splitlines()[0][:200] if str(err) else type(err).__name__
        raise UsageError(f"--ray {address!r}: cannot start Ray: {reason}") from None


def ray_backend(tasks: list[EpisodeTask], runner: Runner) -> Iterator[EpisodeResult]:
    """Ray tasks (one CPU each, no retries) on the Ray that :func:`connect_ray` joined; a lost
    worker becomes a ``crashed`` record. Shuts Ray down when exhausted or closed."""
    import ray

    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_call)
        refs = {remote.remote(runner, t): t for t in tasks}
        remaining = list(refs)
        while remaining:
            done, remaining = ray.wait(remaining, num_returns=1)
            ref = done[0]
            try:
                yield ray.get(ref)
            except Exception as err:
                crash = isinstance(err, ray.exceptions.WorkerCrashedError) or "died" in str(err)
                reason = f"ray: {type(err).__name__}: {str(err).splitlines()[0][:200]}"
                yield EpisodeResult(
                    failed_record(refs[ref], "crashed" if crash else "error", reason)
                )
    finally:
        ray.shutdown()
