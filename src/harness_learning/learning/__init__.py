"""Learning a sub-path: the loop, its memory, the score, the learners, the report.

Owns ``loop`` (ask → perform → score → remember → tell → checkpoint), ``memory``
(trials.jsonl, checkpoint.json, best_path.yaml), ``scoring`` (DESIGN §8–9), ``trial_log``
(the progress line), ``warm_start``, ``report`` (figures and table) and ``learners`` (the
ask/tell learners: GA, CMA-ES, bo, random).
May import: everything below it (``common`` … ``alignment``) and the C++ core.
"""
