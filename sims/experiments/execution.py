"""Flying a campaign's runs: in this process, on a local process pool, or on a Ray cluster.

The one process pool of the project: ``execute`` also flies work that is not a campaign's (the reproduction's
flights, ``sims/experiments/reports/robust.py``) with its own ``fly`` and ``lost``, and ``execute_in_order`` gives
such a caller its results in the order of its specs, as ``map`` would.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, NoReturn, Sequence, TypeVar

from acnfc.critics import Critic
from sims.experiments import interrupts
from sims.config.tree import ACNFCController, FlightConfig
from sims.experiments.runs import error_row, fly_run
from sims.flight.run import run_flight

__all__ = ["RAY_CONNECT_TIMEOUT_S", "RayUnreachable", "WorkerLost", "check_ray_address", "die_with_parent", "execute",
           "execute_in_order", "give_up"]

Spec = TypeVar("Spec")  # what a worker receives (picklable): a RunSpec for a campaign
Result = TypeVar("Result")  # what it returns (picklable): a row for a campaign

#: s, how long joining a Ray cluster may take before the campaign gives up (Ray itself retries for minutes).
RAY_CONNECT_TIMEOUT_S = 15.0


class RayUnreachable(ConnectionError):
    """No Ray cluster answers at the address given (a one-line message saying what to do)."""


_REACHED: set[str] = set()  # addresses that answered in this process (checked once)

_PROBE = ("import sys, ray\n"
          "ray.init(address=sys.argv[1], include_dashboard=False, log_to_driver=False, logging_level='error')\n"
          "print(int(ray.cluster_resources().get('CPU', 0)))\n"
          "ray.shutdown()\n")


def check_ray_address(address: str | None, *, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Raises ``RayUnreachable`` within about ``timeout_s`` unless a Ray cluster answers at ``address``.

    ``ray.init`` retries a dead address for minutes without a word, so the address is tried first: a TCP
    connection to ``host:port`` (refused at once if nothing listens), then ``ray.init`` in a child process
    that is killed after ``timeout_s`` (a port that is open but not Ray's). None (start a local instance)
    needs no check.
    """
    if address is None or address in _REACHED:
        return
    import socket
    import subprocess

    hint = ("start one with 'ray start --head' and pass the address it prints, or leave out --ray-address to start "
            "a local instance")
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if sep and port.isdigit() and host:
        try:
            socket.create_connection((host.strip("[]"), int(port)), timeout=min(5.0, timeout_s)).close()
        except OSError as error:
            reason = error.strerror or type(error).__name__
            raise RayUnreachable(f"no Ray cluster at {address} ({reason.lower()}); {hint}") from None
    try:
        probe = subprocess.run([sys.executable, "-c", _PROBE, address], capture_output=True, text=True,
                               timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise RayUnreachable(f"no Ray cluster answered at {address} within {timeout_s:g} s; {hint}") from None
    if probe.returncode != 0:
        lines = [line for line in probe.stderr.splitlines() if line.strip()]
        last = lines[-1] if lines else f"exit status {probe.returncode}"
        raise RayUnreachable(f"cannot join the Ray cluster at {address}: {last[:200]}; {hint}")
    _REACHED.add(address)


class WorkerLost(RuntimeError):
    """A spec could not be flown (its worker process died twice, or Ray could not run it) and the caller has
    no result to put in its place."""


def give_up(spec: object, message: str) -> NoReturn:
    """A ``lost`` for callers whose results cannot record a failure: raises ``WorkerLost``."""
    raise WorkerLost(f"{message}: {spec!r:.300}")


def execute(
    specs: Sequence[Spec],
    on_result: Callable[[Result], None],
    *,
    backend: str = "local",
    jobs: int | None = None,
    ray_address: str | None = None,
    fly: Callable[[Spec], Result] = fly_run,
    lost: Callable[[Spec, str], Result] = error_row,
) -> None:
    """Flies every spec and calls ``on_result(fly(spec))`` in the calling process as each one finishes.

    Args:
      backend: ``local`` (a process pool over ``jobs`` cores; in this process when jobs is 1) or ``ray``.
      jobs: local worker processes (default: all cores), or the CPUs of a Ray instance started here.
      ray_address: the cluster to join (``auto``, ``ray://host:10001``); None starts a local instance.
      fly: what a worker runs for one spec, a module-level function (``fly_run``; tests substitute failing
        ones). Results arrive in the order they finish, not in the order of ``specs``.
      lost: the result of a spec whose worker died, from the spec and why (``error_row``); ``give_up``
        raises instead.

    A worker that dies (killed, out of memory, a crash in C) breaks the local pool: the runs it may have
    been flying are then flown again one at a time, each in a fresh process, and one that kills its process
    again is ``lost``; the others go on in a new pool. Ray retries a task whose worker died twice, then it
    is ``lost``. An exception that ``fly`` raises is raised here on the local backend, ``lost`` on Ray (a
    ``RayTaskError``). Interrupted (KeyboardInterrupt; SIGINT or SIGTERM under ``interrupts.guard``), it reports the
    runs that finished until then, stops the local workers (the runs they were flying are not reported: a
    ``--resume`` flies them) and raises. ``on_result`` is never interrupted: a signal that arrives in it raises
    after it returns (``interrupts``), so a journal line is written whole or not at all.
    """
    jobs = jobs or os.cpu_count() or 1
    if backend == "ray":
        _execute_ray(specs, on_result, jobs=jobs, address=ray_address, fly=fly, lost=lost)
    elif backend == "local":
        if jobs == 1:
            for spec in specs:
                with interrupts.interruptible():
                    result = fly(spec)
                on_result(result)
            interrupts.check()
        else:
            _execute_pool(list(specs), on_result, jobs=jobs, fly=fly, lost=lost)
    else:
        raise ValueError(f"unknown backend {backend!r}; choose local or ray")


def execute_in_order(
    specs: Sequence[Spec],
    fly: Callable[[Spec], Result],
    *,
    backend: str = "local",
    jobs: int | None = None,
    ray_address: str | None = None,
    lost: Callable[[Spec, str], Result] = give_up,
    on_progress: Callable[[int, int], None] | None = None,
) -> list[Result]:
    """``[fly(spec) for spec in specs]``, flown by ``execute`` (same ``backend``, ``jobs``, ``ray_address``).

    Args:
      fly: a module-level function (workers receive it by name); ``lost`` as for ``execute``, but by default
        ``give_up``: a caller of a plain list has no result to put in place of a lost one.
      on_progress: called with (finished, total) in this process after each result.
    """
    specs = list(specs)
    results: dict[int, Result] = {}

    def on_result(done: tuple[int, Result]) -> None:
        results[done[0]] = done[1]
        if on_progress is not None:
            on_progress(len(results), len(specs))

    execute([(index, fly, spec) for index, spec in enumerate(specs)], on_result, backend=backend, jobs=jobs,
            ray_address=ray_address, fly=_fly_numbered, lost=lambda job, message: (job[0], lost(job[2], message)))
    return [results[index] for index in range(len(specs))]


def _fly_numbered(job: tuple[int, Callable[[Spec], Result], Spec]) -> tuple[int, Result]:
    """In a worker: ``(index, fly(spec))`` of a job ``(index, fly, spec)``; the index puts it back in its place."""
    index, fly, spec = job
    return index, fly(spec)


def _pool_context() -> multiprocessing.context.BaseContext:
    # fork: the workers inherit the kernels the parent compiled or loaded (see _warm_up); elsewhere spawn.
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def die_with_parent() -> None:
    """In each worker: die with the campaign process (Linux), so a SIGKILL of it leaves no orphan behind."""
    # Stopping is the parent's to decide (it stops the workers): a terminal's Ctrl-C reaches every process of
    # the group, and a worker that raised KeyboardInterrupt on its own would print a traceback beside it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked worker would inherit the parent's handler
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() == 1:  # the parent died before prctl took effect
            os._exit(1)


def _warm_up() -> None:
    """Loads the numba kernels and the model once, before forking, so no worker pays for it again."""
    for critic in Critic:
        run_flight(FlightConfig(controller=ACNFCController(critic), duration=0.02))


def _execute_pool(specs: list[Spec], on_result: Callable[[Result], None], *, jobs: int,
                  fly: Callable[[Spec], Result], lost: Callable[[Spec, str], Result]) -> None:
    queue = list(reversed(specs))  # pop() from the end: submission in the given order
    context = _pool_context()
    if context.get_start_method() == "fork":
        _warm_up()
    while queue:
        suspects = _pool_round(queue, on_result, jobs=jobs, context=context, fly=fly)
        for spec in suspects:  # the pool broke: find the run that kills its worker, one at a time
            with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=die_with_parent) as alone:
                try:
                    with interrupts.interruptible():
                        row = alone.submit(fly, spec).result()
                except BrokenProcessPool:
                    row = lost(spec, "the worker process died while flying this run (twice: killed, out of "
                                     "memory or a crash in compiled code)")
            on_result(row)


def _pool_round(queue: list[Spec], on_result: Callable[[Result], None], *, jobs: int,
                context: multiprocessing.context.BaseContext, fly: Callable[[Spec], Result]) -> list[Spec]:
    """Flies from ``queue`` until it is empty (returns []) or a worker dies (returns the runs in flight).

    At most ``jobs`` runs are in the pool at once, so the runs in flight when a worker dies are known.
    """
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=die_with_parent)
    running: dict[Future, Spec] = {}
    try:
        while queue or running:
            while queue and len(running) < jobs:
                spec = queue.pop()
                try:
                    running[pool.submit(fly, spec)] = spec
                except BrokenProcessPool:  # a worker died since the last wait
                    queue.append(spec)
                    return _harvest(running, on_result)
            with interrupts.interruptible():
                done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                spec = running.pop(future)
                try:
                    row = future.result()
                except BrokenProcessPool:
                    running[future] = spec
                    return _harvest(running, on_result)
                on_result(row)
                interrupts.check()
        # Every run is in: the idle workers are ended rather than asked to stop, so that a worker stuck before its
        # first run (a lock held in the parent when it was forked) cannot keep the executor's shutdown waiting.
        _stop_workers(pool)
        return []
    except BaseException:
        # Interrupted: keep what finished meanwhile; the rest stays missing from the journal.
        for future in running:
            if future.done() and not future.cancelled() and future.exception() is None:
                on_result(future.result())
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Ends the pool's workers at once: ``shutdown`` would wait for every run in flight (a whole flight each).

    SIGKILL, not SIGTERM: a worker forked a moment before the interrupt may not have run its initializer yet
    (``die_with_parent``, which gives SIGTERM its default action back), and with the parent's Python handler
    inherited and its main thread blocked (a lock held in the parent at the fork), SIGTERM never ends it; the
    executor's manager thread then spins for ever waiting for it to take its stop sentinel (seen once in 20
    interrupted campaigns under load). A worker holds nothing to lose: the parent records the results.
    """
    # The executor keeps its processes in a private mapping (a public kill_workers arrives in Python 3.14); its
    # manager thread counts the same mapping's live processes before it ends.
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        if process.is_alive():
            process.kill()


def _harvest(running: dict[Future, Spec], on_result: Callable[[Result], None]) -> list[Spec]:
    """After a worker died: records the runs that still finished, returns those the broken pool lost."""
    lost = []
    for future, spec in running.items():
        try:
            on_result(future.result())
        except BrokenProcessPool:
            lost.append(spec)
    running.clear()
    return lost


def _execute_ray(specs: Sequence[Spec], on_result: Callable[[Result], None], *, jobs: int, address: str | None,
                 fly: Callable[[Spec], Result], lost: Callable[[Spec, str], Result]) -> None:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--backend ray needs Ray: pip install 'ray>=2.40'") from None
    started = not ray.is_initialized()
    if started:
        check_ray_address(address)
        options: dict = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            options["num_cpus"] = jobs
        ray.init(address=address, **options)
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(fly)
        window = 4 * max(1, int(ray.cluster_resources().get("CPU", jobs)))
        queue = list(reversed(specs))
        running: dict = {}
        try:
            while queue or running:
                while queue and len(running) < window:
                    spec = queue.pop()
                    running[task.remote(spec)] = spec
                with interrupts.interruptible():
                    done, _ = ray.wait(list(running), num_returns=1)
                for ref in done:
                    spec = running.pop(ref)
                    try:
                        row = ray.get(ref)
                    except ray.exceptions.RayError as error:
                        row = lost(spec, f"Ray could not fly this run: {type(error).__name__}: "
                                         f"{str(error).splitlines()[0] if str(error) else ''}")
                    on_result(row)
                    interrupts.check()
        except BaseException:
            for ref in running:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
