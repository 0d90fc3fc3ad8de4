"""Paths and tasks: waypoints, a sub-path's task file, reconstruction and concatenation.

Owns ``path`` (``Waypoint``, ``Path``, ``Task``; positions [m] in the task's frame) and
``task_file`` (the YAML task format, validated field by field).
May import: ``common`` and the C++ core.
"""
