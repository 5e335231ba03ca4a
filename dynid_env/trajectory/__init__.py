"""Stage 2, trajectories: finite Fourier series with analytic derivatives, limits, JSON/CSV, plots."""

__all__ = []
