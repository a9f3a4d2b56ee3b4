"""Engines: the explicit form evaluated by Pinocchio or by generated closed-form code."""
