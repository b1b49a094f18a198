"""Where evaluation jobs run: local worker processes, or a Ray cluster.

Both executors keep at most `workers` jobs in flight and yield result rows as jobs
finish, in completion order; once `halted()` is true they start no new job and yield
the rows of the jobs still in flight. Each worker process keeps its own environment between
jobs. A worker that dies (a segfault in a driver, the OOM killer) costs the jobs it
had in flight one retry each, run alone; a job that kills its worker again is reported
as an error row.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import signal
import socket
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from navprobe.eval.jobs import EpisodeJob, error_row, run_job

EXECUTORS = ("local", "ray")
WORKER_DEATHS_ALLOWED = 2  # Ray: task retries + 1


Halted = Callable[[], bool]  # asked before each job starts: stop starting jobs?


def never() -> bool:
    """The default `halted`: run every job."""
    return False


class Executor(Protocol):
    """Runs jobs; yields one result row per job."""

    workers: int

    def results(
        self, jobs: list[EpisodeJob], halted: Halted = never
    ) -> Iterator[dict[str, Any]]: ...

    def close(self) -> None: ...


def _die_with_parent() -> None:
    """Worker initializer: the kernel kills this worker when the runner dies (Linux)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers end when their queue closes
        pass


class LocalExecutor:
    """`workers` processes on this machine (spawned: no GL or thread state is inherited).

    `play` is what a worker does with a job (a picklable module-level function).
    """

    def __init__(self, workers: int, play: Callable[[EpisodeJob], dict[str, Any]] = run_job):
        if workers < 1:
            raise ValueError(f"--workers must be at least 1, got {workers}")
        self.workers, self.play = workers, play
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self) -> ProcessPoolExecutor:
        ctx = multiprocessing.get_context("spawn")
        return ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_die_with_parent)

    def results(self, jobs: list[EpisodeJob], halted: Halted = never) -> Iterator[dict[str, Any]]:
        """Rows as jobs finish. Jobs in flight when a worker died are suspects: each one is
        run again alone, and dying alone makes its error row."""
        pending, suspects = deque(jobs), deque()
        in_flight: dict[Future, EpisodeJob] = {}
        alone = False  # the one job in flight is a suspect running alone
        self._pool = self._pool or self._new_pool()
        while pending or suspects or in_flight:
            if halted():  # left for a rerun: nothing of them was kept
                pending.clear()
                suspects.clear()
                if not in_flight:
                    break
            if suspects and not in_flight:
                alone = self._submit(suspects, in_flight)
            elif not suspects and not alone:
                while pending and len(in_flight) < self.workers:
                    if not self._submit(pending, in_flight):
                        break
            if not in_flight:  # the pool broke before taking a job
                self._renew()
                continue
            died = False
            for job, row in self._finished(in_flight):
                died |= row is None
                if row is None and not alone:
                    suspects.append(job)
                else:
                    yield row or error_row(
                        job, "the worker process died running this episode, twice"
                    )
            alone = alone and bool(in_flight)
            if died:
                suspects.extend(in_flight.values())
                in_flight.clear()
                self._renew()

    def _finished(self, in_flight: dict[Future, EpisodeJob]):
        """(job, row or None if its worker died) for the jobs that finish next."""
        done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
        return [(in_flight.pop(f), _row_or_none(f)) for f in done]

    def _submit(self, queue: deque[EpisodeJob], in_flight: dict[Future, EpisodeJob]) -> bool:
        """Submit the job at the head of `queue`; False if the pool is broken."""
        try:
            future = self._pool.submit(self.play, queue[0])
        except BrokenProcessPool:
            return False
        in_flight[future] = queue.popleft()
        return True

    def _renew(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def close(self) -> None:
        """Cancel what has not started and wait for the workers to exit."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _row_or_none(future: Future) -> dict[str, Any] | None:
    """The future's row, or None when its worker process died."""
    try:
        return future.result()
    except BrokenProcessPool:
        return None


class RayExecutor:
    """Jobs as Ray tasks (one CPU each) on a cluster; a local one when `address` is None.

    On a multi-node cluster the evaluation folder must be on a filesystem every node
    shares: workers write their episode folders there directly.
    """

    def __init__(self, workers: int, address: str | None = None):
        if workers < 1:
            raise ValueError(f"--workers must be at least 1, got {workers}")
        try:
            import ray
        except ImportError:
            raise ValueError("the ray executor needs Ray: pip install 'navprobe[ray]'") from None
        if address not in (None, "auto"):
            check_ray_address(address)
        self.workers, self._ray = workers, ray
        local = {"num_cpus": workers} if address is None else {}
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False, **local)  # fmt: skip
        except ConnectionError as e:
            raise ValueError(f"Ray address {address!r} does not answer ({e})") from None
        self._task = ray.remote(num_cpus=1, max_retries=WORKER_DEATHS_ALLOWED - 1)(run_job)

    def results(self, jobs: list[EpisodeJob], halted: Halted = never) -> Iterator[dict[str, Any]]:
        ray = self._ray
        pending, in_flight = deque(jobs), {}
        while pending or in_flight:
            if halted():
                pending.clear()
                if not in_flight:
                    break
            while pending and len(in_flight) < self.workers:
                job = pending.popleft()
                in_flight[self._task.remote(job)] = job
            (ref,), _ = ray.wait(list(in_flight), num_returns=1)
            job = in_flight.pop(ref)
            try:
                yield ray.get(ref)
            except ray.exceptions.RayError as e:  # the worker died (after its retry)
                yield error_row(job, f"Ray task failed: {type(e).__name__}")

    def close(self) -> None:
        self._ray.shutdown()


def check_ray_address(address: str, timeout_s: float = 3.0) -> None:
    """ValueError unless something listens at a Ray `HOST:PORT` (or `ray://HOST:PORT`)."""
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"Ray address {address!r} is not HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise ValueError(
            f"Ray address {address!r} does not answer ({e.strerror or e}); "
            "start the cluster with `ray start --head` or leave --ray-address out"
        ) from None


def make_executor(name: str, workers: int, ray_address: str | None = None) -> Executor:
    """The executor named `name` (local | ray)."""
    if name == "local":
        if ray_address:
            raise ValueError("--ray-address needs --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, ray_address)
    raise ValueError(f"--executor must be one of {', '.join(EXECUTORS)}, got {name!r}")
