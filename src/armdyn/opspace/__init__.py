"""Khatib's operational-space form Λ(q) ẍ + μ(q, q̇) + p(q) = F for one task frame.

``frames`` (the task frame: a frame or link name of the model, or the default tip),
``tasks`` (the task rows: xy, xyphi, position, pose, in base axes at the frame origin,
Pinocchio's LOCAL_WORLD_ALIGNED) and ``space``
(:func:`~armdyn.opspace.space.operational_space`, J, J̇q̇, Λ, J̄, N, μ, p at one
configuration or a batch, as an :class:`~armdyn.opspace.space.OperationalSpace`).
DESIGN.md, Operational space, is the contract.
"""
