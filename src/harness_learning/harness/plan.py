"""The harness (thesis ch. 6, Table 6.1): its plan and its bookkeeping, without ROS.

A harness config (``config/harness.yaml``) names the cables in routing order and, per cable, its
sub-path tasks, one per clip of its route (one or more: sub-path 1 from where the bundle lies
into the first clip, each next one on from the previous one's end into the next clip, no
re-grasp; the thesis' board has two per cable)::

    tasks_dir: tasks            # relative to the config file
    cables:
      - {cable: spc, sub_paths: [spc1, spc2]}
      - ...

:func:`load_plan` refuses, before anything moves, a plan whose task files are missing or do
not chain (a sub-path not starting where the one before it ends, another cable, another frame
or, unless allowed, another orientation), or that has a cable in two tasks of the same clip;
the error names the files and the fields. The final run joins each cable's sub-paths into one
path of one orientation (HarnessDir.cable_path); a board whose route turns the fingers from
clip to clip (harness_learning.harness.generation) has sub-paths of several orientations,
joined by :func:`join_sub_paths` into one path per stretch of one orientation.

Positions [m] in the tasks' frame (panda_link0).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import yaml

from harness_learning.common.quoting import quote_repr
from harness_learning.tasks import path as hl_path

#: [m] farthest a sub-path's start may lie from the previous one's end (path.concatenate's).
JOIN_TOLERANCE = hl_path.JOIN_TOLERANCE


class HarnessError(ValueError):
    """A harness config or directory that cannot be used; the message names files and fields."""


@dataclass(frozen=True)
class SubPath:
    """One sub-path of the plan: its task, its task file, its cable and its place."""

    task: hl_path.Task
    file: FsPath
    index: int  # 0-based in the learning order
    first: bool  # sub-path 1 of its cable (its start: the fingers close on the bundle)
    in_cable: int = 0  # 0-based place in its cable (its clip's place in the route)

    @property
    def name(self) -> str:
        return self.task.name


@dataclass(frozen=True)
class CablePlan:
    """A cable and its sub-paths in route order (one or more)."""

    cable: str
    sub_paths: tuple[SubPath, ...]

    @property
    def clips(self) -> tuple[str, ...]:
        """The clips of its route, in order."""
        return tuple(s.task.clip for s in self.sub_paths)


@dataclass(frozen=True)
class HarnessPlan:
    """The cables in routing order; :attr:`sub_paths` in learning order."""

    source: FsPath
    cables: tuple[CablePlan, ...]

    @property
    def sub_paths(self) -> tuple[SubPath, ...]:
        return tuple(s for c in self.cables for s in c.sub_paths)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.sub_paths]

    def to_dict(self) -> dict[str, Any]:
        return {"cables": [{"cable": c.cable, "sub_paths": [s.name for s in c.sub_paths]}
                           for c in self.cables]}

    def before(self, name: str) -> tuple[SubPath, ...]:
        """The sub-paths learned before `name` (their learned paths build its start state)."""
        names = self.names
        if name not in names:
            raise KeyError(f"{name!r} is not a sub-path of {self.source} (known: {names})")
        return self.sub_paths[:names.index(name)]


def load_plan(config_file: str | os.PathLike[str], one_orientation: bool = True) -> HarnessPlan:
    """The validated plan of a harness config (see the module docstring). one_orientation:
    refuse a cable whose sub-paths turn the fingers (the final run of route_harness and
    learn_offline --harness joins them into one path of one orientation)."""
    source = FsPath(config_file)
    try:
        doc = yaml.safe_load(source.read_text())
    except OSError as error:
        raise HarnessError(f"harness config {source}: cannot read it: {error}") from error
    except yaml.YAMLError as error:
        raise HarnessError(f"harness config {source}: not YAML: {error}") from error
    if not isinstance(doc, Mapping):
        raise HarnessError(f"{source}: expected a mapping with 'cables', got {quote_repr(doc)}")
    unknown = sorted(set(doc) - {"tasks_dir", "cables"})
    if unknown:
        raise HarnessError(f"{source}: unknown key {unknown[0]!r} (known: cables, tasks_dir)")
    tasks_dir = doc.get("tasks_dir", "tasks")
    if not isinstance(tasks_dir, str) or not tasks_dir:
        raise HarnessError(f"{source}: tasks_dir must be a directory name, "
                           f"got {quote_repr(tasks_dir)}")
    base = (source.parent / tasks_dir).resolve()
    cables = doc.get("cables")
    if not isinstance(cables, list) or not cables:
        raise HarnessError(f"{source}: cables must be a non-empty list, got {quote_repr(cables)}")
    plans: list[CablePlan] = []
    for k, entry in enumerate(cables):
        first_index = sum(len(c.sub_paths) for c in plans)
        plans.append(_cable(entry, f"{source}: cables[{k}]", base, first_index, one_orientation))
    plan = HarnessPlan(source, tuple(plans))
    _check_unique(plan)
    return plan


def _cable(entry: Any, where: str, base: FsPath, first_index: int,
           one_orientation: bool) -> CablePlan:
    if not isinstance(entry, Mapping) or set(entry) != {"cable", "sub_paths"}:
        raise HarnessError(f"{where}: expected {{cable: NAME, sub_paths: [TASK1, ...]}}, "
                           f"got {quote_repr(entry)}")
    cable, names = entry["cable"], entry["sub_paths"]
    if not isinstance(cable, str) or not cable:
        raise HarnessError(f"{where}.cable must be a name, got {quote_repr(cable)}")
    if (not isinstance(names, list) or not names
            or not all(isinstance(n, str) and n for n in names)):
        raise HarnessError(f"{where}.sub_paths must be one or more task names (one per clip "
                           f"of the cable's route), got {quote_repr(names)}")
    subs = []
    for j, name in enumerate(names):
        file = base / f"{name}.yaml"
        field = f"{where}.sub_paths[{j}] = {name!r}"
        if not file.is_file():
            raise HarnessError(f"{field}: no task file {file}")
        try:
            task = hl_path.load_task(file)
        except (OSError, ValueError, yaml.YAMLError) as error:
            raise HarnessError(f"{field}: {error}") from error
        if task.name != name:
            raise HarnessError(f"{file}: name = {task.name!r}, but {field}")
        if task.cable != cable:
            raise HarnessError(f"{file}: cable = {task.cable!r}, but {where}.cable = {cable!r}")
        subs.append(SubPath(task, file, first_index + j, first=j == 0, in_cable=j))
    for j, (one, two) in enumerate(itertools.pairwise(subs), start=1):
        gap = float(np.linalg.norm(np.subtract(two.task.start, one.task.end)))
        if gap > JOIN_TOLERANCE:
            raise HarnessError(
                f"{two.file}: start = {list(two.task.start)} is not where sub-path {j} ends "
                f"({one.file}: end = {list(one.task.end)}, {gap * 1e3:.3f} mm away): "
                f"sub-path {j + 1} goes on from there without re-grasp")
        fields = ("frame", "orientation") if one_orientation else ("frame",)
        for field in fields:
            if getattr(one.task, field) != getattr(two.task, field):
                why = (": the final run joins a cable's sub-paths into one path of one "
                       "orientation" if field == "orientation" else "")
                raise HarnessError(f"{two.file}: {field} = {getattr(two.task, field)!r} "
                                   f"differs from {one.file}: {field} = "
                                   f"{getattr(one.task, field)!r}{why}")
    return CablePlan(cable, tuple(subs))


def _check_unique(plan: HarnessPlan) -> None:
    seen_task: dict[str, FsPath] = {}
    seen_clip: dict[tuple[str, str], FsPath] = {}
    seen_cable: dict[str, int] = {}
    for k, c in enumerate(plan.cables):
        if c.cable in seen_cable:
            raise HarnessError(f"{plan.source}: cables[{k}].cable = {c.cable!r} is also "
                               f"cables[{seen_cable[c.cable]}].cable")
        seen_cable[c.cable] = k
        for s in c.sub_paths:
            if s.name in seen_task:
                raise HarnessError(f"{plan.source}: task {s.name!r} appears twice")
            seen_task[s.name] = s.file
            key = (s.task.cable, s.task.clip)
            if key in seen_clip:
                raise HarnessError(f"{seen_clip[key]} and {s.file}: cable = {key[0]!r} in two "
                                   f"tasks of the same clip = {key[1]!r}")
            seen_clip[key] = s.file



def join_sub_paths(paths: list[hl_path.Path], name: str) -> list[hl_path.Path]:
    """A cable's sub-paths (in route order, each starting where the one before ends) joined
    into as few paths as their orientations allow: each stretch of sub-paths with one
    orientation concatenated (path.concatenate), named `name` (one stretch) or
    "<name>.<k>" (k from 1). One path for the thesis' cables; a route whose clips turn the
    fingers gives a path per turn, each turning the fingers along its first segment as the
    sub-path does."""
    if not paths:
        raise ValueError(f"cable {name!r}: no sub-paths to join")
    stretches: list[list[hl_path.Path]] = [[paths[0]]]
    for p in paths[1:]:
        if np.allclose(p.orientation, stretches[-1][-1].orientation, atol=1e-9):
            stretches[-1].append(p)
        else:
            stretches.append([p])
    if len(stretches) == 1:
        return [hl_path.concatenate(stretches[0], name=name)]
    return [hl_path.concatenate(s, name=f"{name}.{k}") for k, s in enumerate(stretches, 1)]


def insertions_due(plan: HarnessPlan, cable_index: int) -> list[tuple[str, str]]:
    """(cable, clip) of every insertion the camera must confirm after cable `cable_index`."""
    return [(c.cable, clip) for c in plan.cables[:cable_index + 1] for clip in c.clips]

