"""Robots: parameters, parameter files, DH tables, URDF building and checking, loading.

``robot`` (:class:`Robot`), ``build`` (a Robot from URDF text or parameters), ``model``
(:func:`load`, every ROBOT form; :class:`Robot` importable from it), ``params`` (planar
arms), ``paramfile`` (TOML/YAML/JSON files, bounded and entity-free), ``dh`` and
``dhmodel``, ``dhurdf`` (DH tables), ``urdf`` and ``urdfcheck`` (URDF built with yourdfpy,
and read as hostile data), ``lock`` (joints fixed at a value), ``erd``
(example-robot-data), ``digest`` (a model's numbers hashed) and ``colors``.
"""
