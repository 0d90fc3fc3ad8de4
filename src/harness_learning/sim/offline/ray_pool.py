"""The offline workers on a Ray cluster (``learn_offline --backend ray``; Ray is optional).

:class:`RayPool` has WorkerPool's ``map``: N Ray actors (one CPU each), each set up once by
``initializer(*initargs)`` — its own simulated world in the task's start state — run
``fn(job)``; the results come back in the jobs' order. An actor that dies during a job (its
process killed, its node lost) costs that job only: a new actor is made and the job run again
in it, at most MAX_DEATHS times in a row. ``address``: a running cluster ("auto", or
"ray://host:10001"); None starts a local Ray with ``workers`` CPUs, shut down by ``close``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from harness_learning.sim.offline.pool import MAX_DEATHS, WorkerDiedError, WorkerError

OBJECT_STORE_BYTES = 100 * 1024 * 1024  # a local Ray's object store (results are small)


class _Actor:
    """One Ray actor: set up by the initializer, then runs jobs."""

    def __init__(self, initializer: Callable[..., Any] | None, initargs: Sequence[Any]) -> None:
        if initializer is not None:
            initializer(*initargs)

    def run(self, fn: Callable[[Any], Any], job: Any) -> Any:
        return fn(job)

    def pid(self) -> int:
        import os

        return os.getpid()


class RayPool:
    """N Ray actors with WorkerPool's map (see the module docstring)."""

    def __init__(self, workers: int, initializer: Callable[..., Any] | None = None,
                 initargs: Sequence[Any] = (), address: str | None = None,
                 max_deaths: int = MAX_DEATHS) -> None:
        try:
            import ray
        except ImportError as error:
            raise RuntimeError("--backend ray needs Ray: pip install 'ray==2.60.0' (an "
                               "optional dependency, see requirements.txt)") from error
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self._ray = ray
        self._own = not ray.is_initialized()
        if self._own:
            options: dict[str, Any] = {"address": address, "include_dashboard": False,
                                       "log_to_driver": False}
            if address is None:
                options |= {"num_cpus": workers, "object_store_memory": OBJECT_STORE_BYTES}
            ray.init(**options)
        self._remote = ray.remote(num_cpus=1, max_restarts=0)(_Actor)
        self._initializer, self._initargs = initializer, tuple(initargs)
        self.workers, self.max_deaths, self.deaths = int(workers), int(max_deaths), 0
        self._actors = [self._new_actor() for _ in range(self.workers)]

    def _new_actor(self) -> Any:
        return self._remote.remote(self._initializer, self._initargs)

    def pids(self) -> list[int]:
        """The actors' process ids (waits for their set-up)."""
        return self._ray.get([a.pid.remote() for a in self._actors])

    def map(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> list[Any]:
        """[fn(job) for job in jobs] on the actors; results in the jobs' order."""
        ray = self._ray
        jobs = list(jobs)
        results: list[Any] = [None] * len(jobs)
        pending, idle = deque(range(len(jobs))), list(range(len(self._actors)))
        running: dict[Any, tuple[int, int]] = {}  # object ref -> (actor, job)
        deaths: dict[int, int] = {}
        while pending or running:
            while idle and pending:
                actor, key = idle.pop(0), pending.popleft()
                running[self._actors[actor].run.remote(fn, jobs[key])] = (actor, key)
            (ref,), _ = ray.wait(list(running), num_returns=1)
            actor, key = running.pop(ref)
            try:
                results[key] = ray.get(ref)
            except ray.exceptions.RayActorError as error:
                self.deaths += 1
                deaths[key] = deaths.get(key, 0) + 1
                if deaths[key] >= self.max_deaths:
                    raise WorkerDiedError(f"job {key} killed {deaths[key]} Ray actors in a "
                                          f"row: {error}") from error
                self._actors[actor] = self._new_actor()
                pending.appendleft(key)
            except ray.exceptions.RayTaskError as error:
                raise WorkerError(f"job {key} failed in a Ray actor: {error}") from error
            idle.append(actor)
        return results

    def close(self) -> None:
        for actor in self._actors:
            self._ray.kill(actor)
        self._actors = []
        if self._own:
            self._ray.shutdown()

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
