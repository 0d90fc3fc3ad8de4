"""The whole harness (thesis ch. 6): the cables in order, their chained sub-paths, the final run.

Owns ``plan`` (harness.yaml: cables, sub-paths, chaining checks), ``directory`` (the harness
directory: state, what a resume skips), ``start`` (what the start of a harness run says) and
``report`` (the harness table).
May import: every other domain of the method and the C++ core; nothing imports it but the
adapters.
"""
