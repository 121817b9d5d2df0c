"""The service's bounded pool of solver processes (`worker.py`), driven from its event loop.

Requests wait in one queue of bounded size; a request that finds it full is refused at once
(`Busy`: HTTP 503 with Retry-After), so that a burst never piles up into waits without end. Each
process takes one request at a time from the queue, so a slow photo holds one process, not the
service. A process that dies while it works (a crash, the kernel's OOM killer, a kill) answers
its request with a 500 and its reason, and is replaced; one that takes longer than the timeout is
killed, answered with a 504, and replaced. A request whose client went away while it waited is
dropped unsolved.
"""

from __future__ import annotations

import asyncio
import math
import multiprocessing
import os
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from .worker import WorkerConfig, serve

# Seconds a new process has to load the package, the site and the camera, and warm up.
START_TIMEOUT = 120.0
# A process that failed to start is tried again after this many seconds.
RESTART_DELAY = 1.0
# The running mean of a job's time that Retry-After is estimated from starts here (s) and moves by
# this fraction of each new job's time.
INITIAL_JOB_SECONDS, JOB_SECONDS_WEIGHT = 1.0, 0.1


class Busy(Exception):
    """The queue is full: try again after `retry_after` seconds."""

    def __init__(self, retry_after: int, reason: str):
        super().__init__(reason)
        self.retry_after, self.reason = retry_after, reason


@dataclass(frozen=True)
class Reply:
    """A job's answer: its HTTP status (200; 422 for input the library refused; 500 for a
    failure or a process that died; 504 for a timeout), the value (200) or the one-line reason,
    and its timings in seconds (queue_s, and the process's own)."""

    status: int
    value: object
    timings: dict = field(default_factory=dict)


@dataclass(eq=False)
class _Job:
    kind: str
    payload: dict
    future: asyncio.Future
    queued: float
    taken: bool = False


class _Died(Exception):
    pass


class _Process:
    """One solver process and the parent's end of its pipe."""

    def __init__(self, context, config: WorkerConfig):
        self.connection, child = context.Pipe()
        self.process = context.Process(target=serve, args=(child, config), name="vlcpose-solver", daemon=True)
        self.process.start()
        # The parent holds no copy of the child's end: its death is then the pipe's end (EOF).
        child.close()
        self.pid = self.process.pid

    def wait_ready(self) -> None:
        """Blocks until the process has loaded everything; RuntimeError saying why it did not."""
        if not self.connection.poll(START_TIMEOUT):
            self.stop()
            raise RuntimeError(f"a solver process did not start within {START_TIMEOUT:g} s")
        try:
            message = self.connection.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"a solver process died while starting ({self.how_it_ended()})") from None
        if message[0] != "ready":
            self.process.join(5)
            raise RuntimeError(f"a solver process could not start: {message[1]}")

    def call(self, message) -> tuple:
        """Sends one job and blocks for its answer; _Died if the process ends first."""
        try:
            self.connection.send(message)
            return self.connection.recv()
        except (EOFError, OSError):
            raise _Died() from None

    def how_it_ended(self) -> str:
        self.process.join(5)
        code = self.process.exitcode
        if code is None:
            return "still running"
        if code < 0:
            try:
                return f"killed by signal {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit code {code}"

    def kill(self) -> None:
        """SIGKILL, without waiting: a call blocked on the pipe then ends with _Died."""
        if self.process.exitcode is None:
            self.process.kill()

    def stop(self) -> None:
        """Asks the process to stop, kills it if it has not within 5 s, and waits for it."""
        try:
            self.connection.send(None)
        except OSError:
            pass
        self.process.join(5)
        self.kill()
        self.process.join()
        self.connection.close()


class WorkerPool:
    """`size` solver processes behind a queue of `queue_size` requests.

    `await start()` starts them (and returns when all are ready), `await submit(kind, payload)`
    answers a `Reply` or raises `Busy`, `await close()` stops them. `status()` is what /healthz
    reports.
    """

    def __init__(self, config: WorkerConfig, size: int, queue_size: int, timeout: float):
        self.config, self.size, self.queue_size, self.timeout = config, size, queue_size, timeout
        self._context = multiprocessing.get_context("spawn")
        # Unbounded: the bound is on the requests still waiting (`_waiting`), not on the jobs in
        # the queue, some of which a client may have left.
        self._queue: asyncio.Queue[_Job] = asyncio.Queue()
        self._waiting = 0
        self._processes: list[_Process | None] = [None] * size
        self._current: list[_Job | None] = [None] * size
        # A thread per process blocks on its pipe; as many again start, stop and replace them.
        self._threads = ThreadPoolExecutor(max_workers=2 * size, thread_name_prefix="vlcpose-pool")
        self._runners: list[asyncio.Task] = []
        self._job_seconds = INITIAL_JOB_SECONDS
        self._closing = False
        self.replaced = self.dropped = 0

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            # One core per process (spawned processes take the environment as it is now).
            os.environ.setdefault(name, "1")
        started = await asyncio.gather(
            *(loop.run_in_executor(self._threads, self._new_process) for _ in range(self.size)), return_exceptions=True
        )
        failed = [error for error in started if isinstance(error, BaseException)]
        if failed:
            await asyncio.gather(
                *(loop.run_in_executor(self._threads, p.stop) for p in started if isinstance(p, _Process))
            )
            raise failed[0]
        self._processes = [process for process in started if isinstance(process, _Process)]  # each, none failed
        self._runners = [asyncio.create_task(self._run(slot), name=f"vlcpose-pool-{slot}") for slot in range(self.size)]

    def _new_process(self) -> _Process:
        process = _Process(self._context, self.config)
        process.wait_ready()
        return process

    async def submit(self, kind: str, payload: dict) -> Reply:
        if self._closing:
            raise Busy(self.retry_after(), "the service is stopping")
        if self._waiting >= self.queue_size:
            raise Busy(
                self.retry_after(),
                f"all {self.size} solver processes are busy and {self.queue_size} requests wait for them",
            )
        job = _Job(kind, payload, asyncio.get_running_loop().create_future(), time.perf_counter())
        job.future.add_done_callback(lambda _: self._left(job))
        self._waiting += 1
        self._queue.put_nowait(job)
        return await job.future

    def _left(self, job: _Job) -> None:
        """A job's future is done: cancelled while it waited (its request's client went away or
        the task awaiting it was cancelled), it frees its place in the queue at once."""
        if not job.taken:
            job.taken = True
            self._waiting -= 1
            self.dropped += 1

    def retry_after(self) -> int:
        """Whole seconds until a request sent now would likely find room in the queue."""
        waiting = self._waiting + sum(job is not None for job in self._current)
        return max(1, math.ceil(self._job_seconds * waiting / self.size))

    async def _run(self, slot: int) -> None:
        while True:
            job = await self._queue.get()
            if job.taken:
                continue  # its client went away while it waited
            job.taken = True
            self._waiting -= 1
            process = self._processes[slot]
            while process is None:
                await self._replace(slot)
                process = self._processes[slot]
            self._current[slot] = job
            started = time.perf_counter()
            reply, broken = await self._call(process, job)
            # (Left set if this task is cancelled: `close` answers it.)
            self._current[slot] = None
            elapsed = time.perf_counter() - started
            self._job_seconds += JOB_SECONDS_WEIGHT * (elapsed - self._job_seconds)
            if not job.future.done():
                job.future.set_result(
                    Reply(reply.status, reply.value, {"queue_s": started - job.queued, **reply.timings})
                )
            if broken:
                await self._replace(slot)

    async def _call(self, process: _Process, job: _Job) -> tuple[Reply, bool]:
        """The job's reply, and whether its process must be replaced."""
        loop = asyncio.get_running_loop()
        call = loop.run_in_executor(self._threads, process.call, (job.kind, job.payload))
        what = "locating a photo" if job.kind == "locate" else "solving"
        try:
            answer = await asyncio.wait_for(asyncio.shield(call), self.timeout)
        except _Died:
            how = await loop.run_in_executor(self._threads, process.how_it_ended)
            return Reply(
                500,
                f"the solver process (pid {process.pid}) died while {what} ({how}); it is being"
                " replaced: the request was not answered, send it again if it did not cause the"
                " crash",
            ), True
        except TimeoutError:
            process.kill()
            try:
                await call
            except _Died:
                pass
            return Reply(
                504,
                f"{what} took longer than the service's timeout of {self.timeout:g} s: its solver"
                f" process (pid {process.pid}) was stopped and is being replaced",
            ), True
        except Exception as exc:  # the pipe itself failed (a message it cannot carry): answered, not lost
            process.kill()
            return Reply(500, f"the request could not be passed to a solver process: {type(exc).__name__}: {exc}"), True
        if answer[0] == "ok":
            return Reply(200, answer[1], answer[2]), False
        return Reply(422 if answer[0] == "refused" else 500, answer[1]), False

    async def _replace(self, slot: int) -> _Process | None:
        """A new process in `slot` (None, after a pause, if it could not start)."""
        old = self._processes[slot]
        self._processes[slot] = None
        loop = asyncio.get_running_loop()
        if old is not None:
            await loop.run_in_executor(self._threads, old.stop)
        try:
            process = await loop.run_in_executor(self._threads, self._new_process)
        except RuntimeError:
            await asyncio.sleep(RESTART_DELAY)
            return None
        self._processes[slot] = process
        self.replaced += 1
        return process

    def status(self) -> dict:
        ready = [p for p in self._processes if p is not None and p.process.is_alive()]
        return {
            "workers": self.size,
            "ready": len(ready),
            "busy": sum(job is not None for job in self._current),
            "queued": self._waiting,
            "dropped": self.dropped,
            "queue_size": self.queue_size,
            "replaced": self.replaced,
            "pids": [p.pid for p in ready],
        }

    async def close(self) -> None:
        self._closing = True
        for runner in self._runners:
            runner.cancel()
        await asyncio.gather(*self._runners, return_exceptions=True)
        unfinished = [job for job in self._current if job is not None]
        while not self._queue.empty():
            job = self._queue.get_nowait()
            if not job.taken:
                unfinished.append(job)
        for job in unfinished:
            job.taken = True
            if not job.future.done():
                job.future.set_result(Reply(503, "the service stopped before this request was answered"))
        loop = asyncio.get_running_loop()
        await asyncio.gather(*(loop.run_in_executor(self._threads, p.stop) for p in self._processes if p is not None))
        self._threads.shutdown(wait=False, cancel_futures=True)
