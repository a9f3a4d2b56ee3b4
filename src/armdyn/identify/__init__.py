"""Identification: a real arm's dynamics, linear in its parameters: τ = Y(q, q̇, q̈) π.

``parameters`` (the standard parameters π: Khalil's names body by body, then the drive
parameters Ia, Fv, Fc, Fo; :func:`~armdyn.identify.parameters.standard_parameters`, the
robot's own π), ``regressor`` (:func:`~armdyn.identify.regressor.regressor`, Y at one
sample or a batch, as a :class:`~armdyn.identify.regressor.Regressor`) and ``base``
(:func:`~armdyn.identify.base.base_parameters`, the identifiable combinations β = K π as
:class:`~armdyn.identify.base.BaseParameters`, found numerically by pivoted QR; needs scipy,
the ``identify`` extra). ``data`` (:func:`~armdyn.identify.data.read_data`, a measured
motion from CSV or .npz), ``filtering`` (resampling, zero-phase low-pass, differentiation
and the regressor's parallel filtering) and ``fit`` (:func:`~armdyn.identify.fit.identify`,
ols or wls on the base regressor, or ``consistent``: every standard parameter with each
body physically consistent, :mod:`~armdyn.identify.consistent`, needs cvxpy; as an
:class:`~armdyn.identify.fit.Identification`).
DESIGN.md, Identification, is the contract.
"""
