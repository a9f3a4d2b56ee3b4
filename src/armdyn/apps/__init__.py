"""Applications: cross-check, solution checking, simulation, visualisation, benchmark."""
