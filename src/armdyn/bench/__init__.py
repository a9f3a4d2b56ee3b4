"""``armdyn bench``: every figure a ratio against a baseline run in the same process.

``cases`` (single configurations, batches, derivations, start-up, the result table) and
``batch`` (closed-form batches of real robots against their peers).
"""
