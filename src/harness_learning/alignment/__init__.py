"""Finding the board: the ArUco marker's pose from the wrist camera and realigned tasks.

Owns ``marker`` (detection, corner refinement, pose averaging), ``config`` (alignment.yaml)
and ``realignment`` (task paths moved with the board; the alignment record).
May import: everything below it (``common`` … ``board``) and the C++ core.
"""
