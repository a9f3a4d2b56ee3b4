"""The symbolic closed form with sympy, in the course's notation.

``derivation`` (M, B, C, G of a planar arm in symbols L, r, m, Izz, g; of any robot with
its model's numbers), ``dh`` (DH tables in symbols a, d, m, rx …), ``treeform`` and
``trigpoly`` (a robot's M, B, C, G as polynomials in cos q, sin q and q, from its model's
numbers, without sympy; the closed form's graph starts there), ``trigsympy`` (those
polynomials as sympy expressions), ``fourier`` (products of sines and cosines as sums),
``notation`` (the symbols and the course's shorthands c12, s123) and ``formats``
(Markdown, LaTeX, JSON and TOML renderings).
"""
