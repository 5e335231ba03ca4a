"""PyBullet helpers: a private physics client, URDF loading (without unresolvable meshes) and
PyBullet's inverse dynamics as the independent reference for the regressor."""

__all__ = []
