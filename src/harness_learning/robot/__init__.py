"""The Panda: robot.yaml read once into typed sections, its description, transit moves.

Owns ``config`` (``RobotConfig``: arm, tool, kinematics, safety envelope, named poses),
``description`` (URDF and the core kinematics built from it), ``transit`` (OMPL moves around
the board between paths), ``ideal_model`` (a kinematic arm with a spring force profile, for
tests and faults).
May import: ``common``, ``tasks``, ``vision``, ``execution`` and the C++ core.
"""
