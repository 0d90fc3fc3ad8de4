"""The checked reading of board.yaml's fields: one error type, and the readers that name the
dotted key and the value in it (used by harness_learning.board.layout, .routing and the
simulation's config)."""

from __future__ import annotations

import math
from typing import Any

from harness_learning.common.quoting import quote_repr


class BoardConfigError(ValueError):
    """A board.yaml entry is missing or out of range; the message names key and value."""


def require(d: dict, key: str, where: str) -> Any:
    """d[key]; `where` is the dotted YAML path of d, used in the error."""
    if not isinstance(d, dict):
        raise BoardConfigError(f"{where}: expected a mapping, got {quote_repr(d)}")
    if key not in d:
        raise BoardConfigError(f"{where}.{key}: missing")
    return d[key]


def number(d: dict, key: str, where: str, lo: float | None = None, hi: float | None = None,
         strict_lo: bool = False) -> float:
    """d[key] as a finite float within [lo, hi] (lo excluded when strict_lo)."""
    v = require(d, key, where)
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: not a number") from None
    if not math.isfinite(x):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: not finite")
    if lo is not None and (x <= lo if strict_lo else x < lo):
        rel = ">" if strict_lo else ">="
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: must be {rel} {lo}")
    if hi is not None and x > hi:
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: must be <= {hi}")
    return x


def positive(d: dict, key: str, where: str) -> float:
    """d[key] as a finite float > 0."""
    return number(d, key, where, lo=0.0, strict_lo=True)


def vector(d: dict, key: str, where: str, n: int) -> tuple[float, ...]:
    """d[key] as a tuple of n finite floats."""
    v = require(d, key, where)
    if not isinstance(v, list | tuple) or len(v) != n:
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: expected a list of {n} numbers")
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: expected numbers") from None
    if not all(math.isfinite(x) for x in out):
        raise BoardConfigError(f"{where}.{key} = {quote_repr(v)}: not finite")
    return out
