"""The harness board: its cables, connector blocks and clips, and the planner's scene.

Owns ``layout`` (board.yaml read into ``Board``, ``CableConfig``, ``ClipConfig``,
``RoutingRules``; positions [m] in the board frame), ``fields`` (the checked readers and
``BoardConfigError``), ``routes`` (the routes' plane geometry and its checks at load),
``routing`` (every generated sub-path's points, the top camera's view, the checks that need the
robot or the camera) and ``scene`` (the board as collision boxes in ``panda_link0``).
May import: ``common``, ``tasks``, ``vision``, ``execution``, ``robot`` and the C++ core.
"""
