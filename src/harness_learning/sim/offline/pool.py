"""Worker processes for the offline learning loop and the benchmarks, surviving worker deaths.

:class:`WorkerPool` runs ``fn(job)`` for many jobs in N spawned worker processes, each set up
once by ``initializer(*initargs)`` (e.g. its own simulated world in the task's start state).
``map`` returns the results in the jobs' order, whatever the order they finish in. A worker
that dies during a job (SIGKILL, a segfault in MuJoCo, the OOM killer) costs that job only:
a new worker is started and the job is run again in it; a job that kills ``max_deaths``
workers in a row raises :class:`WorkerDiedError`. An exception raised by ``fn`` is not a death:
it ends the map with :class:`WorkerError` carrying the worker's traceback.

The Ray variant (``--backend ray``) is :class:`harness_learning.sim.offline.ray_pool.RayPool`, with
the same ``map``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from multiprocessing.connection import Connection, wait
from typing import Any

MAX_DEATHS = 3  # workers one job may kill before the pool gives up on it


class WorkerError(RuntimeError):
    """fn raised in a worker; the message holds the worker's traceback."""


class WorkerDiedError(RuntimeError):
    """A job killed MAX_DEATHS workers in a row."""


def _serve(conn: Connection, initializer: Callable[..., Any] | None,
           initargs: Sequence[Any]) -> None:
    """A worker's loop: set up, then (key, fn, job) in, (key, ok, value) out; None ends it.
    Ctrl-C is the parent's to handle (it closes the pool): the worker ignores SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        if initializer is not None:
            initializer(*initargs)
    except Exception:  # reported to the parent, which raises it
        conn.send((None, False, traceback.format_exc()))
        return
    conn.send((None, True, None))  # ready
    while True:
        message = conn.recv()
        if message is None:
            return
        key, fn, job = message
        try:
            value = fn(job)
        except Exception:  # reported to the parent
            conn.send((key, False, traceback.format_exc()))
        else:
            conn.send((key, True, value))


def _child_sys_path() -> list[str]:
    """sys.path for a worker: without the source directories that catkin's devel-space
    ``harness_learning/__init__.py`` put in front of it when it was imported (a spawned child
    given them first would import the sources' package, which lacks the built core); the
    child's own import of the devel package puts them back."""
    import harness_learning

    own = os.path.dirname(os.path.dirname(os.path.abspath(harness_learning.__file__)))
    return [p for p in sys.path if os.path.abspath(p or ".") == own
            or not os.path.isfile(os.path.join(p or ".", "harness_learning", "__init__.py"))]


@contextmanager
def _spawn_path() -> Iterator[None]:
    saved = list(sys.path)
    sys.path[:] = _child_sys_path()
    try:
        yield
    finally:
        sys.path[:] = saved


class _Slot:
    """One worker process, its pipe end and the key of the job it runs (None: idle)."""

    def __init__(self, context: Any, initializer: Callable[..., Any] | None,
                 initargs: Sequence[Any]) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, initializer, initargs),
                                       daemon=True)
        with _spawn_path():
            self.process.start()
        child.close()
        self.key: int | None = None
        self.ready = False

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.process.join(timeout=5.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


class WorkerPool:
    """N worker processes (multiprocessing 'spawn': no state copied from the parent)."""

    def __init__(self, workers: int, initializer: Callable[..., Any] | None = None,
                 initargs: Sequence[Any] = (), max_deaths: int = MAX_DEATHS) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers, self.max_deaths = int(workers), int(max_deaths)
        self._context = mp.get_context("spawn")
        self._initializer, self._initargs = initializer, tuple(initargs)
        self._slots = [self._new_slot() for _ in range(self.workers)]
        self.deaths = 0  # workers that died during a job since the pool was made

    def _new_slot(self) -> _Slot:
        return _Slot(self._context, self._initializer, self._initargs)

    @property
    def pids(self) -> list[int]:
        """The worker processes' ids (a replaced worker has a new one)."""
        return [s.process.pid for s in self._slots if s.process.pid is not None]

    def busy_pids(self) -> list[int]:
        """Ids of the workers running a job now."""
        return [s.process.pid for s in self._slots if s.key is not None and s.process.pid]

    def wait_ready(self) -> None:
        """Block until every worker has set up (e.g. before timing a map)."""
        for slot in self._slots:
            while not slot.ready:
                message = self._receive(slot) if slot.conn.poll(1.0) else _NOTHING
                if message is None:
                    self._replace(slot, {}, deque())  # raises: died while setting up
                if message is not _NOTHING:
                    _, ok, value = message
                    if not ok:
                        raise WorkerError(f"worker {slot.process.pid} failed setting up:\n"
                                          f"{value}")
                    slot.ready = True

    def map(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> list[Any]:
        """[fn(job) for job in jobs], run in the workers; results in the jobs' order."""
        jobs = list(jobs)
        results: list[Any] = [None] * len(jobs)
        for key, value in self._run(fn, jobs):
            results[key] = value
        return results

    def imap_unordered(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[Any]:
        """fn(job) for each job, as they finish (multiprocessing.Pool.imap_unordered)."""
        for _, value in self._run(fn, list(jobs)):
            yield value

    def _run(self, fn: Callable[[Any], Any], jobs: list[Any]) -> Iterator[tuple[int, Any]]:
        pending = deque(range(len(jobs)))
        deaths: dict[int, int] = {}
        left = len(jobs)
        while left:
            for slot in self._slots:
                if slot.ready and slot.key is None and pending:
                    slot.key = pending.popleft()
                    slot.conn.send((slot.key, fn, jobs[slot.key]))
            waiting = {slot.conn: slot for slot in self._slots}
            sentinels = {slot.process.sentinel: slot for slot in self._slots}
            for ready in wait([*waiting, *sentinels]):
                slot = waiting.get(ready) or sentinels[ready]
                if slot not in self._slots:
                    continue  # replaced earlier in this round
                message = self._receive(slot)
                if message is _NOTHING:
                    continue
                if message is None:
                    self._replace(slot, deaths, pending)
                    continue
                key, ok, value = message
                if not ok:
                    where = "setting up" if key is None else f"job {key}"
                    raise WorkerError(f"worker {slot.process.pid} failed {where}:\n{value}")
                if key is None:
                    slot.ready = True
                    continue
                slot.key = None
                deaths.pop(key, None)
                left -= 1
                yield key, value

    @staticmethod
    def _receive(slot: _Slot) -> Any:
        """The slot's next message; None when its worker is dead, _NOTHING when there is
        none yet."""
        try:
            if slot.conn.poll():
                return slot.conn.recv()
        except (EOFError, OSError):
            return None
        return _NOTHING if slot.process.is_alive() else None

    def _replace(self, slot: _Slot, deaths: dict[int, int], pending: deque[int]) -> None:
        """A dead worker: a new one in its place; its job (if any) first in the queue."""
        slot.process.join()
        code = slot.process.exitcode
        slot.conn.close()
        self._slots[self._slots.index(slot)] = self._new_slot()
        if slot.key is None:
            if not slot.ready:
                raise WorkerDiedError(f"worker {slot.process.pid} died while setting up "
                                      f"(exit code {code})")
            return
        self.deaths += 1
        deaths[slot.key] = deaths.get(slot.key, 0) + 1
        if deaths[slot.key] >= self.max_deaths:
            raise WorkerDiedError(f"job {slot.key} killed {deaths[slot.key]} workers in a row "
                                  f"(last exit code {code})")
        pending.appendleft(slot.key)

    def close(self) -> None:
        for slot in self._slots:
            slot.stop()
        self._slots = []

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_NOTHING = object()
