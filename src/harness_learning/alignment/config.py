"""Configuration of the alignment node (config/alignment.yaml), validated at load.

Frames: positions in panda_link0 [m]; quaternions (x, y, z, w); the hand–eye transform maps
the wrist camera's optical frame (x right, y down, z ahead) into ``hand_eye.parent_link``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from harness_learning.alignment.marker import MarkerConfig
from harness_learning.common.rotations import pose_matrix

__all__ = ["AlignmentConfig", "CaptureConfig", "HandEye", "ViewPose", "load_alignment_config"]


def _vector(values: Any, n: int, where: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where} must be a list of {n} numbers, got {values!r}") from error
    if len(out) != n or not all(np.isfinite(out)):
        raise ValueError(f"{where} must be a list of {n} finite numbers, got {values!r}")
    return out


def _unit_quaternion(values: Any, where: str) -> tuple[float, float, float, float]:
    q = _vector(values, 4, where)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"{where} must be a unit quaternion (x, y, z, w), got norm {norm:.4f}")
    return tuple(v / norm for v in q)  # type: ignore[return-value]


def _positive(values: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in values and default is not None:
        return default
    v = values.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
        raise ValueError(f"{where}.{key} must be a positive number, got {v!r}")
    return float(v)


def _known(values: Any, keys: set[str], where: str) -> dict[str, Any]:
    if not isinstance(values, dict):
        raise ValueError(f"{where} must be a mapping, got {values!r}")
    unknown = set(values) - keys
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}")
    return values


@dataclass(frozen=True)
class HandEye:
    """T_parent_camera: the wrist camera's optical frame in ``parent_link`` (a URDF link)."""

    parent_link: str
    translation: tuple[float, float, float]  # [m]
    rotation: tuple[float, float, float, float]  # x, y, z, w

    @property
    def matrix(self) -> np.ndarray:
        return pose_matrix(self.translation, self.rotation)


@dataclass(frozen=True)
class ViewPose:
    """Where the arm looks at the marker: TCP position [m] and orientation (x, y, z, w);
    lift [m]: first rise this far above the current TCP; speed [m/s]; settle [s] (ROS time)
    of stillness before the first image."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    lift: float
    speed: float
    settle: float


@dataclass(frozen=True)
class CaptureConfig:
    """detections: images averaged per calibrate/realign; timeout [s] (ROS time) for them;
    max_joint_skew [s]: largest gap between an image's stamp and the joint state used."""

    detections: int
    timeout: float
    max_joint_skew: float


@dataclass(frozen=True)
class AlignmentConfig:
    marker: MarkerConfig
    hand_eye: HandEye
    view: ViewPose
    capture: CaptureConfig
    planar: bool  # realign as a slide on the table (x, y, yaw), see realignment.board_shift
    max_shift: float  # [m] a larger marker displacement is refused as a wrong detection


def load_alignment_config(filename: str | Path) -> AlignmentConfig:
    """Read and validate config/alignment.yaml; errors name the key and the value."""
    data = yaml.safe_load(Path(filename).read_text(encoding="utf-8"))
    where = str(filename)
    top = _known(data, {"marker", "hand_eye", "view", "capture", "realign"}, where)
    for key in ("marker", "hand_eye", "view", "capture", "realign"):
        if key not in top:
            raise ValueError(f"{where}: missing section {key!r}")
    marker = MarkerConfig.from_dict(_known(top["marker"], set(MarkerConfig.__dataclass_fields__),
                                           "marker"))
    he = _known(top["hand_eye"], {"parent_link", "translation", "rotation"}, "hand_eye")
    if not isinstance(he.get("parent_link"), str) or not he["parent_link"]:
        raise ValueError(f"hand_eye.parent_link must be a link name, got {he.get('parent_link')!r}")
    hand_eye = HandEye(he["parent_link"], _vector(he.get("translation"), 3, "hand_eye.translation"),
                       _unit_quaternion(he.get("rotation"), "hand_eye.rotation"))
    v = _known(top["view"], {"position", "orientation", "lift", "speed", "settle"}, "view")
    lift = v.get("lift", 0.0)
    if isinstance(lift, bool) or not isinstance(lift, int | float) or not 0.0 <= lift <= 0.3:
        raise ValueError(f"view.lift must be in [0, 0.3] m, got {lift!r}")
    view = ViewPose(_vector(v.get("position"), 3, "view.position"),
                    _unit_quaternion(v.get("orientation"), "view.orientation"), float(lift),
                    _positive(v, "speed", "view"), _positive(v, "settle", "view", 0.2))
    c = _known(top["capture"], {"detections", "timeout", "max_joint_skew"}, "capture")
    n = c.get("detections")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100:
        raise ValueError(f"capture.detections must be an integer in 1..100, got {n!r}")
    capture = CaptureConfig(n, _positive(c, "timeout", "capture"),
                            _positive(c, "max_joint_skew", "capture", 0.01))
    r = _known(top["realign"], {"planar", "max_shift"}, "realign")
    if not isinstance(r.get("planar"), bool):
        raise ValueError(f"realign.planar must be true or false, got {r.get('planar')!r}")
    return AlignmentConfig(marker, hand_eye, view, capture, r["planar"],
                           _positive(r, "max_shift", "realign"))
