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
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence

import roslaunch
import roslaunch.parent
import roslaunch.pmon
import roslaunch.rlutil

FINISHER = "supervisor"  # the required node whose clean exit is a finished launch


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


def main(argv: Sequence[str] | None = None, launch: str = "learn.launch",
         finisher: str = FINISHER) -> None:
    """Run `launch` (launch/harness.launch: finisher harness_supervisor) with an exit status."""
    args, port = parse_args(sys.argv[1:] if argv is None else argv)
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
