"""Stage 3, excitation design: the constrained optimisation of a trajectory for a criterion plugin."""

__all__ = []
