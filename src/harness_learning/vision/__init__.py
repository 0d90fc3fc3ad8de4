"""The top camera's view of the board: binarisation against a static frame and the
clip-insertion check (thesis 4.2.1, 5.1.4).

Owns ``clip_check`` (images BGR uint8; pixel rectangles x right, y down).
May import: ``common``, ``tasks``.
"""
