"""MuJoCo world of the harness board."""
