"""Where the robot's start states of the harness come from, without ROS.

On the robot there are no saved world states: each sub-path's learning starts from the state
the earlier sub-paths' *learned* paths leave, reached by moves from what the harness supervisor
itself left on the board (the world it *knows*), and only from that. What it knows is one of:

* :data:`HARNESS_START`: nothing routed, the fingers closed on the first cable at the first
  sub-path's start (a new harness: the operator prepares it as for learn.launch);
* :func:`at_start` of a sub-path: the board in that sub-path's start state, the fingers holding
  its bundle at its start (a learning leaves it so: each trial ends with the cell's restore);
* None: unknown (a resume: the process that left the board is gone).

From sub-path k-1's start, sub-path k's start is k-1's learned path executed; when k is a
cable's first sub-path, the fingers then let go and grasp k's bundle at k's start
(:class:`StartMoves`). From anything else the operator sets the state up and confirms it
(:func:`describe_learning_start`, :func:`describe_final_start` say what it is). The final run
starts from :data:`HARNESS_START` (or, resumed at cable k, with cables 0..k-1 routed by the
final run and the fingers at cable k's first sub-path's start): after the learning the board has
every cable routed, so on the robot the final run always asks the operator first.
Positions [m] in the tasks' frame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from harness_learning.harness.plan import HarnessPlan, SubPath

HARNESS_START = "<harness start>"


def at_start(name: str) -> str:
    """The known world: sub-path `name`'s start state."""
    return f"{name}:start"


@dataclass(frozen=True)
class StartMoves:
    """How the robot reaches a start state: execute the learned paths of `execute` (sub-path
    names, in order), then (`regrasp`) release and grasp the next bundle at its task's start;
    or (`confirm`) nothing moves until the operator has set the state up and confirmed it."""

    execute: tuple[str, ...] = ()
    regrasp: bool = False
    confirm: bool = False

    @property
    def moves(self) -> bool:
        return bool(self.execute) or self.regrasp


def learning_start_moves(plan: HarnessPlan, name: str, world: str | None) -> StartMoves:
    """The moves from the known `world` to sub-path `name`'s start state."""
    earlier = plan.before(name)  # KeyError naming the plan for an unknown name
    sub = plan.sub_paths[len(earlier)]
    if world == at_start(name) or (not earlier and world == HARNESS_START):
        return StartMoves()
    if earlier and world == at_start(earlier[-1].name):
        return StartMoves(execute=(earlier[-1].name,), regrasp=sub.first)
    return StartMoves(confirm=True)


def final_start_moves(plan: HarnessPlan, cable_index: int, world: str | None) -> StartMoves:
    """The moves to the start of the final run's cable `cable_index` (the first this process
    runs): nothing from :data:`HARNESS_START` for cable 0, else the operator's confirmation."""
    if not 0 <= cable_index < len(plan.cables):
        raise ValueError(f"final run: cable index {cable_index} outside 0..{len(plan.cables) - 1}"
                         f" of {plan.source}")
    if cable_index == 0 and world == HARNESS_START:
        return StartMoves()
    return StartMoves(confirm=True)


def _clips(subs: Sequence[SubPath]) -> str:
    """"clip1", "clip1 and clip2", "clip1, clip2 and clip3"."""
    clips = [s.task.clip for s in subs]
    return clips[0] if len(clips) == 1 else f"{', '.join(clips[:-1])} and {clips[-1]}"


def _names(subs: Sequence[SubPath]) -> str:
    names = [s.name for s in subs]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _at(sub: SubPath) -> str:
    x, y, z = (float(v) for v in sub.task.start)
    return f"({x:.3f}, {y:.3f}, {z:.3f}) m in {sub.task.frame}"


def describe_learning_start(plan: HarnessPlan, name: str,
                            sources: Mapping[str, str]) -> list[str]:
    """What the board must look like for sub-path `name` to start, a line per cable. Each
    earlier sub-path's learned path is named by `sources` (HarnessDir.learned_sources: its
    best_path.yaml, or its task file when it finished without a successful trial)."""
    earlier = plan.before(name)
    sub = plan.sub_paths[len(earlier)]

    def learned(done: SubPath) -> str:
        return sources.get(done.name, f"{done.name}: not learned")

    lines = []
    for cable in plan.cables:
        done = [s for s in cable.sub_paths if s in earlier]
        if cable.cable != sub.task.cable and done == list(cable.sub_paths):
            lines.append(f"cable {cable.cable}: routed through {_clips(done)} as its learned "
                         f"paths leave it ({', '.join(learned(s) for s in done)})")
        elif cable.cable == sub.task.cable and sub.first:
            lines.append(f"cable {cable.cable}: not routed; the fingers closed on it at "
                         f"{sub.name}'s start {_at(sub)}")
        elif cable.cable == sub.task.cable:
            last = done[-1]
            paths = ("'s learned path leaves it" if len(done) == 1
                     else "' learned paths leave it")
            lines.append(f"cable {cable.cable}: in {_clips(done)} as {_names(done)}{paths} "
                         f"({', '.join(learned(s) for s in done)}), the fingers still closed "
                         f"on it at {last.name}'s end = {sub.name}'s start {_at(sub)}")
        else:
            lines.append(f"cable {cable.cable}: not routed, where it lies at the harness start")
    return lines


def describe_final_start(plan: HarnessPlan, cable_index: int) -> list[str]:
    """What the board must look like for the final run's cable `cable_index` to start."""
    lines = []
    for k, cable in enumerate(plan.cables):
        one = cable.sub_paths[0]
        if k < cable_index:
            lines.append(f"cable {cable.cable}: routed through {_clips(cable.sub_paths)} by "
                         "the final run")
        elif k == cable_index:
            lines.append(f"cable {cable.cable}: not routed; the fingers closed on it at "
                         f"{one.name}'s start {_at(one)}")
        else:
            lines.append(f"cable {cable.cable}: not routed, where it lies at the harness start")
    return lines
