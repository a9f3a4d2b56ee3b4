"""Symbolic closed form: derivation with sympy, notation, renderings and code generation."""
