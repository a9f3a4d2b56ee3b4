"""Engines: :class:`~armdyn.engine.base.Engine`, the Pinocchio reference, closed forms."""
