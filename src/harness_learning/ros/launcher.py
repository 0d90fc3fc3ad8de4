"""``rosrun harness_learning learn [-p PORT] [name:=value ...]``: launch/learn.launch with an
exit status.

Plain ``roslaunch`` exits 0 when a required node dies (roslaunch 1.15: its process monitor
shuts the launch down and ``main`` returns normally), so a script cannot tell a finished run
from a crashed simulation. This runs the same launch file through roslaunch's own API
(``ROSLaunchParent``, the class ``roslaunch`` itself uses) with a process listener, and exits

* 0 when the first required node to end is the supervisor with exit status 0 (learning
  stopped on its budget or saturation), or when the launch was interrupted (Ctrl-C);
* 1 when a required node ended otherwise: sim_node killed, the supervisor failing (its log
  names why, e.g. the lost learning server), …; the message names the node and its status.

Nodes with ``respawn`` (learning_server) are restarted by roslaunch and do not count.

route_harness ``board:=FILE`` without ``harness_config:=`` (:func:`harness_board_arguments`)
learns the board's own harness: generated (harness_learning.harness.generation, as plan_board)
into ``RUN_DIR/board_plan`` before the launch, which then gets its harness.yaml, tasks/,
camera.yaml (the clips' regions in the top camera image), first task and task order. A board
it refuses exits 2 naming the field and the value, nothing launched or written; a
RUN_DIR/board_plan the board no longer gives (a resume after the board changed) exits 1, left
as it is.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import roslaunch
import roslaunch.parent
import roslaunch.pmon
import roslaunch.rlutil

from harness_learning.board.fields import BoardConfigError
from harness_learning.harness import generation
from harness_learning.harness.plan import HarnessError

FINISHER = "supervisor"  # the required node whose clean exit is a finished launch
PACKAGE_ROOT = Path(__file__).resolve().parents[3]
#: harness.launch's arguments that board:= sets from the generated harness
DERIVED = ("tasks_dir", "camera_config", "first_task", "task_order")


def node_name(process_name: str) -> str:
    """roslaunch's process name ("/sim_node-2", "sim_node-2") → the node name ("sim_node")."""
    base = process_name.strip("/").rsplit("-", 1)
    return base[0] if len(base) == 2 and base[1].isdigit() else process_name.strip("/")


class DeathLog(roslaunch.pmon.ProcessListener):
    """The (node, exit status) of every process that ended while the launch ran, in order;
    exit status None: unknown, negative: killed by that signal."""

    def __init__(self) -> None:
        self.deaths: list[tuple[str, int | None]] = []

    def process_died(self, process_name: str, exit_code: int | None) -> None:
        self.deaths.append((node_name(process_name), exit_code))


def exit_status(deaths: Iterable[tuple[str, int | None]], required: set[str],
                finisher: str = FINISHER) -> tuple[int, str]:
    """(status, why) of the launch from the deaths of its processes (see the module
    docstring)."""
    for name, code in deaths:
        if name not in required:
            continue
        if name == finisher and code == 0:
            return 0, ""
        how = ("killed by signal " + str(-code) if code is not None and code < 0
               else f"exit status {code}")
        return 1, f"learn: required node {name} ended ({how}): the launch failed"
    return 0, ""


def parse_args(argv: Sequence[str]) -> tuple[list[str], int | None]:
    """(the launch arguments, each name:=value; the master's port of ``-p PORT``, as
    roslaunch's, or None)."""
    args, port, rest = [], None, list(argv)
    while rest:
        arg = rest.pop(0)
        if arg in ("-p", "--port"):
            value = rest.pop(0) if rest else ""
            if not value.isdigit() or not 0 < int(value) < 65536:
                raise SystemExit(f"learn: -p needs a port number, got {value[:200]!r}")
            port = int(value)
            continue
        name, sep, _ = arg.partition(":=")
        if not sep or not name:
            raise SystemExit(f"learn: arguments are name:=value (launch/learn.launch's args) "
                             f"and -p PORT, got {arg[:200]!r}")
        args.append(arg)
    return args, port


def harness_board_arguments(args: Sequence[str]) -> list[str]:
    """harness.launch's name:=value arguments, with ``board:=FILE`` and no ``harness_config:=``
    turned into the board's generated harness in RUN_DIR/board_plan (module docstring;
    RUN_DIR: ``run_dir:=`` from the current directory, else harness.launch's default
    runs/harness). BoardConfigError for a
    board it refuses (nothing written), HarnessError for a board_plan it no longer gives."""
    given = dict(a.split(":=", 1) for a in args)
    if "board" not in given or "harness_config" in given:
        return list(args)
    clash = sorted(k for k in DERIVED if k in given)
    if clash:
        raise HarnessError(f"{clash[0]}:={given[clash[0]]} does not go with board:= (the "
                           "board's generated harness sets it); give harness_config:= too")
    board = Path(given["board"]).resolve()
    run_dir = Path(given.get("run_dir") or PACKAGE_ROOT / "runs" / "harness").resolve()
    out = run_dir / generation.PLAN_DIR
    harness = generation.plan_board(board)
    changed = generation.changed_files(harness, out)
    if changed:
        raise HarnessError(f"{changed[0]}: not what {board} generates now: the board changed "
                           "since the run began (resume it with its board, or another run_dir)")
    generation.write_harness(harness, out)
    names = [g.task.name for g in harness.tasks]
    derived = {"board": str(board), "run_dir": str(run_dir),
               "harness_config": str(out / "harness.yaml"),
               "tasks_dir": str(out / "tasks"), "camera_config": str(out / "camera.yaml"),
               "first_task": names[0], "task_order": f"[{', '.join(names)}]"}
    return [a for a in args if a.split(":=", 1)[0] not in ("board", "run_dir")] + [
        f"{k}:={v}" for k, v in derived.items()]


def main(argv: Sequence[str] | None = None, launch: str = "learn.launch",
         finisher: str = FINISHER,
         prepare: Callable[[Sequence[str]], list[str]] | None = None) -> None:
    """Run `launch` (launch/harness.launch: finisher harness_supervisor) with an exit status;
    prepare: turns the arguments into the launch's (harness_board_arguments)."""
    args, port = parse_args(sys.argv[1:] if argv is None else argv)
    if prepare is not None:
        try:
            args = prepare(args)
        except BoardConfigError as error:
            print(f"{launch}: {error}", file=sys.stderr)
            sys.exit(generation.INVALID_BOARD)
        except (HarnessError, OSError) as error:
            print(f"{launch}: {error}", file=sys.stderr)
            sys.exit(1)
    launch_file = roslaunch.rlutil.resolve_launch_arguments(["harness_learning", launch])[0]
    run_id = roslaunch.rlutil.get_or_generate_uuid(None, False)
    roslaunch.configure_logging(run_id)
    log = DeathLog()
    parent = roslaunch.parent.ROSLaunchParent(run_id, [(launch_file, args)], port=port,
                                              process_listeners=[log])
    parent.start()
    try:
        parent.spin()
    finally:
        parent.shutdown()
    required = {node.name for node in parent.config.nodes if node.required}
    status, why = exit_status(log.deaths, required, finisher)
    if why:
        print(why, file=sys.stderr)
    sys.exit(status)
