"""Changes to config/board.yaml given on the command line: ``KEY=VALUE`` or ``KEY*=FACTOR``.

KEY is a dotted path into the YAML mapping; ``*`` stands for every entry of a mapping and a
number for a list index. ``fingers.pad_friction*=1.3`` multiplies the pad friction by 1.3;
``cables.*.bend_stiffness*=1.3`` every bundle's bending stiffness; ``contact.friction.0*=1.3``
the sliding friction of every contact (cables, board, clips); ``fingers.grasp=weld`` sets a
value (parsed as YAML). A key that does not exist or a value that is not a number where a
factor applies is refused naming it (quoted in <= 200 characters).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import yaml

from harness_learning.common.quoting import quote, quote_repr

#: The +30 % perturbation of the issue's sim-to-real stand-in (pad friction, bundle stiffness,
#: board friction).
PERTURBED_BOARD = ("fingers.pad_friction*=1.3", "cables.*.bend_stiffness*=1.3",
                   "cables.*.twist_stiffness*=1.3", "contact.friction.0*=1.3")


def apply_overrides(raw: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """A copy of the parsed board.yaml `raw` with every override applied in order."""
    out = copy.deepcopy(raw)
    for override in overrides:
        key, scale, value = _parse(override)
        parts = key.split(".")
        for parent, last in _targets(out, parts, override):
            old = parent[last]
            if scale:
                if isinstance(old, bool) or not isinstance(old, int | float):
                    raise ValueError(f"board override {quote(override)}: {key} is "
                                     f"{quote(repr(old))}, not a number to scale")
                parent[last] = float(old) * value
            else:
                parent[last] = value
    return out


def _parse(override: str) -> tuple[str, bool, Any]:
    if "=" not in override:
        raise ValueError(f"board override {quote(override)} is not KEY=VALUE or KEY*=FACTOR")
    key, text = override.split("=", 1)
    scale = key.endswith("*")
    key = key[:-1] if scale else key
    if not key:
        raise ValueError(f"board override {quote(override)} has no key")
    value = yaml.safe_load(text)
    if scale and (isinstance(value, bool) or not isinstance(value, int | float)):
        raise ValueError(f"board override {quote(override)}: factor {quote(text)} is not a "
                         "number")
    return key, scale, value


def _targets(node: Any, parts: list[str], override: str) -> list[tuple[Any, Any]]:
    """(container, key) of every place the dotted key names."""
    head, rest = parts[0], parts[1:]
    if isinstance(node, dict):
        keys = list(node) if head == "*" else [head]
    elif isinstance(node, list) and head.isdigit():
        keys = [int(head)]
    else:
        keys = []
    found = []
    for k in keys:
        if (isinstance(node, dict) and k not in node) or (
                isinstance(node, list) and not 0 <= k < len(node)):
            raise ValueError(f"board override {quote(override)}: no {quote_repr(k)} in the "
                             "board config")
        found += [(node, k)] if not rest else _targets(node[k], rest, override)
    if not keys:
        raise ValueError(f"board override {quote(override)}: {quote_repr(head)} does not name an "
                         "entry of the board config")
    return found
