"""MuJoCo world of the harness board: cables, clips, fingers, F/T sensor and cameras."""

from .config import BoardConfig, BoardConfigError, load_board_config
from .fault import SimulationFault
from .world import World

__all__ = ["BoardConfig", "BoardConfigError", "SimulationFault", "World", "load_board_config"]
