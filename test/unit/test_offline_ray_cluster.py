"""learn_offline --backend ray --ray-address on a two-node Ray cluster started on this machine
(ray_pool.LocalCluster: a head and a second raylet, 1 CPU each, a small object store, their
own temp dirs and free ports on 127.0.0.1, token authentication with a token of their own):
the trials run on both nodes and are the trials of one local worker process; a client the
cluster refuses gets one line naming what it lacks. The README's Ray commands parse."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path as FsPath

import pytest

from harness_learning.sim.offline.learn import main, parser

ray = pytest.importorskip("ray")
from harness_learning.sim.offline.ray_pool import (  # noqa: E402
    LocalCluster,
    RayClusterError,
    check_cluster_access,
    free_port,
)

ROOT = FsPath(__file__).resolve().parents[2]
ARGS = ["--task", "spc1", "--seed", "4", "--population", "2", "--elite", "1", "--learner", "ga",
        "--budget", "2", "--no-report"]  # one generation: a trial for each of the two actors
SAME = ("trial", "generation", "path", "success", "insertion", "forces", "score", "noise_seed")


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster((1, 1)) as c:  # stopped (its processes, its directory) whatever happens
        yield c


def _env(home: FsPath, **auth: str) -> dict[str, str]:
    """This process' environment without Ray's auth variables, with `auth` and HOME=home (no
    ~/.ray/auth_token of the machine's seen)."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("RAY_AUTH") and k != "RAY_ADDRESS"}
    return env | {"HOME": str(home)} | auth


def _start_learn_offline(run_dir: FsPath, address: str, env: dict[str, str]) -> subprocess.Popen:
    """learn_offline (ARGS, 2 Ray actors on the cluster at `address`) in a process of its own
    with `env`, its output piped."""
    return subprocess.Popen(
        [sys.executable, str(ROOT / "nodes" / "learn_offline"), *ARGS, "--backend", "ray",
         "--ray-address", address, "--workers", "2", "--run-dir", str(run_dir)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        stdin=subprocess.DEVNULL)


def _lines(run_dir: FsPath) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "trials.jsonl").read_text().splitlines()]


def test_trials_run_on_both_nodes_and_are_the_one_worker_runs(cluster, tmp_path) -> None:
    # on the cluster, while one local worker process makes the same trials here
    ray_run = _start_learn_offline(tmp_path / "ray", cluster.address,
                                   _env(tmp_path, **cluster.client_env))
    try:
        assert main([*ARGS, "--backend", "process", "--workers", "1",
                     "--run-dir", str(tmp_path / "one")]) == 0
        stdout, stderr = ray_run.communicate(timeout=300)
    finally:
        ray_run.kill()
    assert ray_run.returncode == 0, stdout[-2000:] + stderr[-3000:]
    assert "ray: 2 actors on 2 node(s)" in stdout
    lines = _lines(tmp_path / "ray")
    assert len(lines) == 2
    assert {t["ray_node"] for t in lines} == set(cluster.node_ids())
    assert len({t["worker"] for t in lines}) == 2
    assert ([{k: t[k] for k in SAME} for t in lines]
            == [{k: t[k] for k in SAME} for t in _lines(tmp_path / "one")])


REFUSALS = {  # case -> (the client's RAY_AUTH_* variables, learn_offline's last line)
    "no-token-mode": ({}, "refused the connection: it uses token authentication and "
                      "RAY_AUTH_MODE is unset here, so no token was sent. Set RAY_AUTH_MODE=token"),
    "wrong-token": ({"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": "0" * 64},
                    "refused the authentication token from RAY_AUTH_TOKEN: it is not the "
                    "cluster's"),
    "no-token": ({"RAY_AUTH_MODE": "token"},
                 "RAY_AUTH_MODE=token but this machine has no Ray authentication token "
                 "(RAY_AUTH_TOKEN is unset and ~/.ray/auth_token does not exist)"),
}


def test_a_refused_client_is_told_in_one_line_what_it_lacks(cluster, tmp_path) -> None:
    runs = {}
    for name, (auth, _) in REFUSALS.items():  # at once: each is mostly its start-up
        home = tmp_path / name
        home.mkdir()
        runs[name] = _start_learn_offline(home / "run", cluster.address, _env(home, **auth))
    for name, (_, says) in REFUSALS.items():
        stdout, stderr = runs[name].communicate(timeout=300)
        assert runs[name].returncode == 1, f"{name}:\n{stdout[-2000:]}{stderr[-3000:]}"
        last = stderr.strip().splitlines()[-1]
        assert last.startswith("learn_offline: ") and says in last, f"{name}:\n{stderr[-3000:]}"
        assert "Traceback" not in stderr, name
        trials = tmp_path / name / "run" / "trials.jsonl"
        assert not trials.exists() or not trials.read_text().strip(), name


def test_an_address_where_nothing_listens_is_named_at_once() -> None:
    address = f"127.0.0.1:{free_port()}"
    with pytest.raises(RayClusterError, match=f"no Ray cluster answers at {address}"):
        check_cluster_access(address)
    with pytest.raises(RayClusterError, match="the port 'x' is not a number"):
        check_cluster_access("127.0.0.1:x")


def _ray_section_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Learning on a Ray cluster", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    joined = re.sub(r"\\\n", " ", "\n".join(blocks))
    return [w for w in (shlex.split(line.replace("$HEAD_IP", "192.0.2.10")
                                    .replace("$PWD", str(ROOT)), comments=True)
                        for line in joined.splitlines()) if w]


def test_the_readme_ray_commands_have_only_options_that_exist() -> None:
    commands = _ray_section_commands()
    learn = [w[3:] for w in commands if w[:3] == ["rosrun", "harness_learning", "learn_offline"]]
    assert len(learn) == 2 and any("--harness" in a for a in learn)
    for args in learn:
        parsed = parser().parse_args(args)  # exits (a failure) on an unknown option
        assert parsed.backend == "ray" and parsed.ray_address == "192.0.2.10:6379"
    from ray.scripts.scripts import cli  # the `ray` command's click group

    rays = [w for w in commands if w[0] == "ray"]
    assert {w[1] for w in rays} >= {"start", "get-auth-token", "status", "stop"}
    for words in rays:
        command = cli.commands[words[1]]
        options = {o for p in command.params for o in p.opts}
        unknown = [w for w in words[2:] if w.startswith("--") and w.split("=")[0] not in options]
        assert unknown == [], f"ray {words[1]} has no {unknown}"
