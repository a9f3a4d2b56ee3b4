"""Code from the closed form: one expression graph, one printer walk, one rule set a language.

``graph`` (the graph and its builder), ``closed`` (a robot's M, B, C, G as a graph),
``sympy_`` (sympy expressions as a graph), ``evaluate`` (a graph evaluated with numpy),
``printer`` (the walk), the rules ``c``, ``numpy_``, ``jax_``, ``casadi_`` and ``js``,
``runtime`` (the compiled kernel) and ``cache`` (kept kernels, data only).
"""
