"""The harness board: its cables, connector blocks and clips, and the planner's scene.

Owns ``layout`` (board.yaml read into ``Board``, ``CableConfig``, ``ClipConfig``; positions
[m] in the board frame) and ``scene`` (the board as collision boxes in ``panda_link0``).
May import: ``common``, ``tasks``, ``vision``, ``execution``, ``robot`` and the C++ core.
"""
