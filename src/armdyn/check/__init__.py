"""Checking: independent solvers against Pinocchio, and a user's solution entry by entry.

``crosscheck`` (the solvers and identities, with ``samples``, its configurations, and
``identities``, its finite-difference and identity rows), ``planar3`` (the course's 3-link
closed form by hand), ``flipped`` (a wrong-sign Christoffel alternative), ``solutionfile``
and ``solution`` (solution files read as data), ``solution_check`` and ``diagnose`` (the
tutor's verdicts), ``report`` (their text and JSON).
"""
