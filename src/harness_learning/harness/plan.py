"""The harness (thesis ch. 6, Table 6.1): its plan and its bookkeeping, without ROS.

A harness config (``config/harness.yaml``) names the cables in routing order and, per cable, its
two sub-path tasks (sub-path 1 into the first clip, sub-path 2 on from its end into the second,
no re-grasp)::

    tasks_dir: tasks            # relative to the config file
    cables:
      - {cable: spc, sub_paths: [spc1, spc2]}
      - ...

:func:`load_plan` refuses, before anything moves, a plan whose task files are missing or do
not chain (sub-path 2 not starting where sub-path 1 ends, another cable), or that has a cable
in two tasks of the same clip; the error names the files and the fields.

Positions [m] in the tasks' frame (panda_link0).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import yaml

from harness_learning.common.quoting import quote_repr
from harness_learning.tasks import path as hl_path

#: [m] farthest sub-path 2's start may lie from sub-path 1's end (path.concatenate's).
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

    @property
    def name(self) -> str:
        return self.task.name


@dataclass(frozen=True)
class CablePlan:
    """A cable and its two sub-paths (sub-path 1, sub-path 2)."""

    cable: str
    sub_paths: tuple[SubPath, SubPath]

    @property
    def clips(self) -> tuple[str, str]:
        return (self.sub_paths[0].task.clip, self.sub_paths[1].task.clip)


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


def load_plan(config_file: str | os.PathLike[str]) -> HarnessPlan:
    """The validated plan of a harness config (see the module docstring)."""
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
        plans.append(_cable(entry, f"{source}: cables[{k}]", base, 2 * k))
    plan = HarnessPlan(source, tuple(plans))
    _check_unique(plan)
    return plan


def _cable(entry: Any, where: str, base: FsPath, first_index: int) -> CablePlan:
    if not isinstance(entry, Mapping) or set(entry) != {"cable", "sub_paths"}:
        raise HarnessError(f"{where}: expected {{cable: NAME, sub_paths: [TASK1, TASK2]}}, "
                           f"got {quote_repr(entry)}")
    cable, names = entry["cable"], entry["sub_paths"]
    if not isinstance(cable, str) or not cable:
        raise HarnessError(f"{where}.cable must be a name, got {quote_repr(cable)}")
    if (not isinstance(names, list) or len(names) != 2
            or not all(isinstance(n, str) and n for n in names)):
        raise HarnessError(f"{where}.sub_paths must be two task names, got {quote_repr(names)}")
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
        subs.append(SubPath(task, file, first_index + j, first=j == 0))
    one, two = subs
    gap = float(np.linalg.norm(np.subtract(two.task.start, one.task.end)))
    if gap > JOIN_TOLERANCE:
        raise HarnessError(
            f"{two.file}: start = {list(two.task.start)} is not where sub-path 1 ends "
            f"({one.file}: end = {list(one.task.end)}, {gap * 1e3:.3f} mm away): sub-path 2 "
            "goes on from there without re-grasp")
    for field in ("frame", "orientation"):
        if getattr(one.task, field) != getattr(two.task, field):
            raise HarnessError(f"{two.file}: {field} = {getattr(two.task, field)!r} differs "
                               f"from {one.file}: {field} = {getattr(one.task, field)!r}")
    return CablePlan(cable, (one, two))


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



def insertions_due(plan: HarnessPlan, cable_index: int) -> list[tuple[str, str]]:
    """(cable, clip) of every insertion the camera must confirm after cable `cable_index`."""
    return [(c.cable, clip) for c in plan.cables[:cable_index + 1] for clip in c.clips]

