"""The offline workers on a Ray cluster (``learn_offline --backend ray``; Ray is optional).

:class:`RayPool` has WorkerPool's ``map``: N Ray actors (one CPU each, spread over the
cluster's nodes), each set up once by ``initializer(*initargs)`` — its own simulated world in
the task's start state — run ``fn(job)``; the results come back in the jobs' order. A result
with a dict ``extra`` (a TrialOutcome) gets the id of the Ray node that made it as
``extra["ray_node"]`` (trials.jsonl's field beside ``worker``, the actor's pid). An actor that
dies during a job (its process killed, its node lost) costs that job only: a new actor is made
and the job run again in it, at most MAX_DEATHS times in a row.

``address``: a running cluster — its GCS address HOST:PORT (``ray start --head --port PORT``
on HOST), "auto" (the one started on this machine) or "ray://HOST:10001" (Ray Client, which
needs the ray[client] extra that requirements.txt does not install) —; None starts a local
Ray with ``workers`` CPUs, shut down by ``close``. The cluster must have ``workers`` CPUs.

Token authentication (Ray 2.60): a head started while a token exists (``~/.ray/auth_token``,
the file ``RAY_AUTH_TOKEN_PATH`` names, or ``RAY_AUTH_TOKEN``), or with
``RAY_AUTH_MODE=token``, refuses every process that does not send that token, and a client
given an explicit address sends one only when ``RAY_AUTH_MODE=token`` is set in its own
environment (``ray.init`` turns it on by itself only for ``address="auto"``). The token is
looked up in that order: ``RAY_AUTH_TOKEN``, then ``RAY_AUTH_TOKEN_PATH``, then
``~/.ray/auth_token``; ``ray get-auth-token`` on the head prints it (``--generate``: makes one
first). Before connecting, :func:`check_cluster_access` asks the cluster once and turns a
refusal into a :class:`RayClusterError` that names what is missing (Ray's own would be a
``ConnectionError`` after 20 s of retries). The same variables must be set where each node's
``ray start`` runs: a node's actors inherit its environment, not the client's.

:class:`LocalCluster`: a head and worker raylets on this machine (tests, benchmarks), each
``ray start --block`` in a session of its own, stopped by ending those sessions' processes.

(Over 400 lines: the pool, the access check it makes and the local cluster it is tested and
measured on stay together, so that what Ray 2.60 asks of a cluster — its token, its ports, its
CPUs — is written in one module.)
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path as FsPath
from typing import Any

from harness_learning.sim.offline.pool import MAX_DEATHS, WorkerDiedError, WorkerError

OBJECT_STORE_BYTES = 100 * 1024 * 1024  # a local Ray's object store (results are small)
PROBE_TIMEOUT = 5.0  # [s] for the TCP connect and the GCS request of check_cluster_access
START_TRIES = 3  # `ray start` runs of a LocalCluster node before it gives up
TOKEN_HELP = ("the cluster's token (`ray get-auth-token` on the head prints it) in "
              "RAY_AUTH_TOKEN, in the file RAY_AUTH_TOKEN_PATH names, or in ~/.ray/auth_token")


class RayClusterError(RuntimeError):
    """A Ray cluster that cannot be used: not reachable, refusing this client's token, too
    few CPUs; the message names the address and what is missing."""


def _token_source() -> str:
    """Where Ray takes this process' token from (the first of RAY_AUTH_TOKEN,
    RAY_AUTH_TOKEN_PATH, ~/.ray/auth_token that is set), as a phrase for an error message."""
    env = os.environ
    if env.get("RAY_AUTH_TOKEN"):
        return "RAY_AUTH_TOKEN"
    if env.get("RAY_AUTH_TOKEN_PATH"):
        return f"RAY_AUTH_TOKEN_PATH ({env['RAY_AUTH_TOKEN_PATH']})"
    return f"~/.ray/auth_token ({FsPath.home() / '.ray' / 'auth_token'})"


def check_cluster_access(address: str) -> None:
    """Raise RayClusterError, naming what is missing, when the Ray cluster whose GCS is at
    `address` (HOST:PORT) cannot be reached or refuses this process' authentication (its
    environment's RAY_AUTH_* variables); return when it answers. "auto" and "ray://"
    addresses are left to ray.init."""
    env = os.environ
    if address == "auto" or "://" in address or ":" not in address:
        return
    host, port_text = address.rsplit(":", 1)
    try:
        port = int(port_text)
    except ValueError:
        raise RayClusterError(f"--ray-address {address!r}: the port {port_text!r} is not a "
                              "number (HOST:PORT of the head's GCS, `ray start --head --port "
                              "PORT`)") from None
    try:
        socket.create_connection((host.strip("[]"), port), timeout=PROBE_TIMEOUT).close()
    except OSError as error:
        raise RayClusterError(f"no Ray cluster answers at {address} ({error}): start its head "
                              f"with `ray start --head --port {port}` on {host}, or give its "
                              "address in --ray-address") from None
    from ray._private.ray_constants import KV_NAMESPACE_SESSION
    from ray._raylet import AuthenticationTokenLoader, GcsClient
    from ray.exceptions import AuthenticationError

    mode = env.get("RAY_AUTH_MODE", "")
    token_mode = mode.lower() == "token"
    # Ray's own loader looks for the token; without one its GCS client aborts the process
    if token_mode and not AuthenticationTokenLoader.instance().has_token(ignore_auth_mode=True):
        path = env.get("RAY_AUTH_TOKEN_PATH", "")
        where = (f"RAY_AUTH_TOKEN_PATH={path} is not a file with a token" if path else
                 "RAY_AUTH_TOKEN is unset and ~/.ray/auth_token does not exist")
        raise RayClusterError(f"RAY_AUTH_MODE=token but this machine has no Ray "
                              f"authentication token ({where}): give {TOKEN_HELP}")
    try:
        GcsClient(address=address).internal_kv_get(b"session_name", KV_NAMESPACE_SESSION,
                                                    timeout=PROBE_TIMEOUT)
    except AuthenticationError:
        if not token_mode:
            now = f"RAY_AUTH_MODE={mode}" if mode else "RAY_AUTH_MODE is unset"
            raise RayClusterError(
                f"the Ray cluster at {address} refused the connection: it uses token "
                f"authentication and {now} here, so no token was sent. Set "
                f"RAY_AUTH_MODE=token and give {TOKEN_HELP}") from None
        raise RayClusterError(
            f"the Ray cluster at {address} refused the authentication token from "
            f"{_token_source()}: it is not the cluster's. Give {TOKEN_HELP}") from None
    except Exception as error:  # a port that is not a Ray GCS, a GCS in trouble
        raise RayClusterError(f"the Ray GCS at {address} does not answer: "
                              f"{type(error).__name__}: {error}") from None


class _Actor:
    """One Ray actor: set up by the initializer, then runs jobs."""

    def __init__(self, initializer: Callable[..., Any] | None, initargs: Sequence[Any]) -> None:
        import ray

        self._node = ray.get_runtime_context().get_node_id()
        if initializer is not None:
            initializer(*initargs)

    def run(self, fn: Callable[[Any], Any], job: Any) -> Any:
        result = fn(job)
        extra = getattr(result, "extra", None)
        if isinstance(extra, dict):
            extra["ray_node"] = self._node
        return result

    def where(self) -> tuple[int, str]:
        """(this actor's pid, its Ray node id)."""
        return os.getpid(), self._node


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
            else:
                check_cluster_access(address)
            try:
                ray.init(**options)
            except (ConnectionError, RuntimeError, ray.exceptions.RayError) as error:
                raise RayClusterError(f"cannot connect to the Ray cluster at {address}: "
                                      f"{error}") from None
        cpus = ray.cluster_resources().get("CPU", 0.0)
        if cpus < workers:
            self._shutdown()
            raise RayClusterError(f"--workers {workers} needs {workers} CPUs of the Ray "
                                  f"cluster{f' at {address}' if address else ''}, which has "
                                  f"{cpus:g} (one per actor; `ray start --num-cpus N` sets a "
                                  "node's)")
        self._remote = ray.remote(num_cpus=1, max_restarts=0,
                                  scheduling_strategy="SPREAD")(_Actor)
        self._initializer, self._initargs = initializer, tuple(initargs)
        self.workers, self.max_deaths, self.deaths = int(workers), int(max_deaths), 0
        self._actors = [self._new_actor() for _ in range(self.workers)]

    def _new_actor(self) -> Any:
        return self._remote.remote(self._initializer, self._initargs)

    def placement(self) -> list[tuple[int, str]]:
        """(pid, Ray node id) of each actor (waits for their set-up)."""
        return [tuple(x) for x in self._ray.get([a.where.remote() for a in self._actors])]

    def pids(self) -> list[int]:
        """The actors' process ids (waits for their set-up)."""
        return [pid for pid, _ in self.placement()]

    def wait_ready(self) -> None:
        """Block until every actor has set up (e.g. before timing a map)."""
        self.placement()

    def describe(self) -> str:
        """'ray: N actors on K nodes (node abcd1234: pids ...; ...)' (waits for set-up)."""
        nodes: dict[str, list[int]] = {}
        for pid, node in self.placement():
            nodes.setdefault(node, []).append(pid)
        return (f"ray: {self.workers} actors on {len(nodes)} node(s) ("
                + "; ".join(f"node {n[:8]}: pid {', '.join(map(str, p))}"
                            for n, p in nodes.items()) + ")")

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

    def _shutdown(self) -> None:
        if self._own:
            self._ray.shutdown()

    def close(self) -> None:
        for actor in self._actors:
            self._ray.kill(actor)
        self._actors = []
        self._shutdown()

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on `host` now (the OS's pick)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _session_pids(session: int) -> list[int]:
    """The live processes of session `session` (Linux: /proc/PID/stat's state and session
    fields; zombies left out, a signal cannot end them)."""
    pids = []
    for stat in FsPath("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] != "Z" and int(fields[3]) == session:
            pids.append(int(stat.parent.name))
    return pids


_NODES_SCRIPT = """
import json, sys
from ray._raylet import GcsClient
from ray.core.generated.gcs_pb2 import GcsNodeInfo
infos = GcsClient(address=sys.argv[1]).get_all_node_info(
    timeout=10, state_filter=GcsNodeInfo.GcsNodeState.ALIVE).values()
print(json.dumps([{"node_id": i.node_id.hex(), "temp_dir": i.temp_dir,
                   "head": i.is_head_node} for i in infos]))
"""


class LocalCluster:
    """A Ray cluster on this machine: a head and len(cpus) - 1 worker raylets, node k with
    cpus[k] CPUs and an object store of object_store_bytes, each its own ``ray start
    --block`` (a session of its own, so that :meth:`stop` ends its processes and no one
    else's) with its own temp dir under a new directory in /tmp (Ray's socket paths must stay
    short) and free ports on `host`; token authentication with a token of its own (the file
    ``token_file``; :attr:`client_env` is what a client adds to its environment). A context
    manager: ``with LocalCluster((1, 1)) as cluster: ... cluster.address ...``."""

    def __init__(self, cpus: Sequence[int] = (1, 1), object_store_bytes: int = 80_000_000,
                 host: str = "127.0.0.1", start_timeout: float = 60.0) -> None:
        if not cpus or min(cpus) < 1:
            raise ValueError(f"cpus must be >= 1 for each node, got {list(cpus)}")
        self.cpus, self.object_store_bytes = [int(c) for c in cpus], int(object_store_bytes)
        self.host, self.start_timeout = host, float(start_timeout)
        self.root = FsPath(tempfile.mkdtemp(prefix="hlray-"))
        self.token_file = self.root / "auth_token"
        self.token_file.write_text(secrets.token_hex(32))
        self.address = ""  # HOST:PORT of the head's GCS, once started
        self._ports: set[int] = set()
        self.client_env = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(self.token_file)}
        self._nodes: list[tuple[subprocess.Popen, FsPath]] = []

    def _env(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_TOKEN"}
        return env | self.client_env

    def _port(self) -> int:
        """A free port on host not handed to this cluster before."""
        while (port := free_port(self.host)) in self._ports:
            pass
        self._ports.add(port)
        return port

    def _start_node(self, k: int) -> None:
        """Start node k; a `ray start` that exits before it has started (a port another
        process took meanwhile) is tried again with new ports, START_TRIES times in all."""
        name = "head" if k == 0 else f"node{k}"
        for attempt in range(1, START_TRIES + 1):
            temp = self.root / f"{name}-{attempt}"
            ports = ["--node-manager-port", "--object-manager-port", "--metrics-export-port",
                     "--dashboard-agent-listen-port", "--dashboard-agent-grpc-port",
                     "--runtime-env-agent-port"]
            if k == 0:
                self.address = f"{self.host}:{self._port()}"
                role = ["--head", "--port", self.address.rsplit(":", 1)[1],
                        "--include-dashboard", "false"]
                ports += ["--dashboard-port"]
            else:
                role = ["--address", self.address]
            beside = FsPath(sys.executable).with_name("ray")  # the venv's `ray`
            command = [str(beside) if beside.exists() else "ray", "start", *role, "--block",
                       "--node-ip-address", self.host, "--num-cpus", str(self.cpus[k]),
                       "--object-store-memory", str(self.object_store_bytes),
                       "--temp-dir", str(temp), "--disable-usage-stats",
                       *[x for p in ports for x in (p, str(self._port()))]]
            with (self.root / f"{name}.log").open("a") as log:
                log.write(f"--- attempt {attempt}: {' '.join(command)}\n")
                log.flush()
                process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, env=self._env(),
                                           start_new_session=True)
            self._nodes.append((process, temp))
            deadline = time.monotonic() + self.start_timeout
            while "Ray runtime started." not in self.log(k).rsplit("--- attempt", 1)[-1]:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"ray start of {name} timed out:\n{self.log(k)[-3000:]}")
                if process.poll() is not None:
                    break
                time.sleep(0.2)
            else:
                return
            self._end(process)
            self._nodes.pop()
        raise RuntimeError(f"ray start of {name} exited {START_TRIES} times:\n"
                           f"{self.log(k)[-4000:]}")

    def log(self, k: int) -> str:
        """The output of node k's `ray start` so far."""
        name = "head" if k == 0 else f"node{k}"
        path = self.root / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def nodes(self) -> list[dict[str, Any]]:
        """The cluster's alive nodes: [{"node_id", "temp_dir", "head"}] (asked of its GCS in a
        process with client_env)."""
        out = subprocess.run([sys.executable, "-c", _NODES_SCRIPT, self.address],
                             env=self._env(), capture_output=True, text=True, timeout=60)
        if out.returncode:
            raise RuntimeError(f"the GCS at {self.address} did not list its nodes:\n"
                               f"{out.stderr[-2000:]}")
        return json.loads(out.stdout.strip().splitlines()[-1])

    def node_ids(self) -> list[str]:
        """The Ray node id of each node, in cpus' order (the head first)."""
        by_dir = {FsPath(n["temp_dir"]).resolve(): n["node_id"] for n in self.nodes()}
        return [by_dir[temp.resolve()] for _, temp in self._nodes]

    def start(self) -> LocalCluster:
        """Start the head, then the workers; return once every node is alive in the GCS."""
        try:
            for k in range(len(self.cpus)):
                self._start_node(k)
            deadline = time.monotonic() + self.start_timeout
            while len(self.nodes()) < len(self.cpus):
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{len(self.cpus)} Ray nodes started, the GCS lists "
                                       f"{len(self.nodes())}")
                time.sleep(0.5)
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self, grace: float = 15.0) -> None:
        """End every node (workers first): SIGTERM to its `ray start`, which drains the node
        and stops its processes; after `grace` [s], SIGKILL to what is left of its session.
        Then the directory goes."""
        for process, _ in reversed(self._nodes):
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace
        for process, _ in reversed(self._nodes):
            self._end(process, max(0.1, deadline - time.monotonic()))
        self._nodes = []
        shutil.rmtree(self.root, ignore_errors=True)

    @staticmethod
    def _end(process: subprocess.Popen, wait: float = 0.0) -> None:
        """Wait up to `wait` [s] for `process` (a `ray start`), then SIGKILL every process
        left in its session and reap it."""
        try:
            process.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            pass
        for _ in range(50):  # a process forked while the others are killed is seen next
            left = _session_pids(process.pid)
            if not left:
                break
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.1)
        process.wait()

    def __enter__(self) -> LocalCluster:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
