"""Executing one path without ROS: what the learning server and the simulation runner share.

Owns ``server_config`` (the server's parameters), ``validation`` (a goal checked field by field
and brought into the base frame), ``planning`` (the straight-segment joint plan and its checks),
``force_recording`` (tare and the contact-force record against the force limit),
``waypoint_timing`` (when each waypoint was passed, from the measured joint states),
``arm_state`` (the latest joint state and the hold), ``trajectory_follower`` (a joint
trajectory followed in time). Frames: the robot base ``panda_link0``; units m, rad, s, N.
May import: ``common``, ``tasks``, ``vision`` and the C++ core.
"""
