"""The learning loop on the simulated world without ROS (an adapter, as ros/ is for ROS).

learn (the learn_offline command for one task), harness (the command's entry point, and
``--harness``: a whole harness in harness.launch's layout), world_cell (the cell: trials in
worker processes, each with its own world), pool (worker processes that survive worker deaths),
ray_pool (the same on a Ray cluster), board_overrides (changes to board.yaml from the command
line). It may import harness_learning.sim; the method never imports it.
"""
