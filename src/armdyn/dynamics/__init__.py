"""The explicit form M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ and its engines.

``form`` (:class:`ExplicitForm`, the pair order, entry names), ``structure`` (entries
zero by the chain's structure), ``base`` (the engine interface), ``reference`` (the
Pinocchio engine), ``eligibility`` (which robots get a closed form), ``engines``
(:func:`explicit_form` and the choice of engine), ``torques`` and ``simulate``.
"""
