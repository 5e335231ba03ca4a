"""Off-screen frames of an arm: PyBullet's TINY renderer in a private DIRECT client.

The viewer is separate from the backend's simulation (it only poses a copy of
the URDF), so rendering works the same for every backend -- simulated,
replayed or real -- and needs no display.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError

__all__ = ["ArmViewer"]


class ArmViewer:
    """Render an arm at joint positions ``q`` as an ``(height, width, 3)`` uint8 image.

    Parameters
    ----------
    urdf_path : str
        The arm's URDF (loaded with ``URDF_USE_INERTIA_FROM_FILE``, fixed base).
    joint_names : list of str
        Names of the joints that ``q`` sets, in order.
    width, height : int
        Image size in pixels.
    """

    def __init__(self, urdf_path, joint_names, width: int = 320, height: int = 240) -> None:
        import pybullet as p
        from dynid_env.backends.bullet.client import PrivateBulletClient
        from dynid_env.backends.bullet.urdf_loading import load_urdf

        if urdf_path is None:
            raise InputError("rendering needs a robot model with a URDF (this backend has none)")
        if width < 8 or height < 8:
            raise InputError(f"render_size must be at least 8 x 8 pixels, got {width} x {height}")
        self._p = p
        self.width, self.height = int(width), int(height)
        self._client = PrivateBulletClient(p.DIRECT)
        self._body = load_urdf(self._client.loadURDF, urdf_path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
        by_name = {self._client.getJointInfo(self._body, j)[1].decode(): j
                   for j in range(self._client.getNumJoints(self._body))}
        self._idx = [by_name[name] for name in joint_names]
        centre, reach = self._reach()
        # Look at the arm from the side, framing the sphere it can sweep (any pose fits).
        self._target = centre.tolist()
        distance = 1.15 * reach / np.tan(np.radians(30.0))
        self._view = p.computeViewMatrixFromYawPitchRoll(self._target, distance, 0.0, -10.0, 0.0, 2)
        self._proj = p.computeProjectionMatrixFOV(60.0, self.width / self.height, 0.01, 4.0 * distance)

    def _reach(self):
        """Base position and radius of the sphere the arm sweeps (from link frames and centres of mass).

        Collision-shape AABBs are not used: URDFs for identification often have visuals only.
        """
        c, body = self._client, self._body
        base = np.asarray(c.getBasePositionAndOrientation(body)[0])
        reach = 0.1
        for link in range(c.getNumJoints(body)):
            state = c.getLinkState(body, link)
            com, frame = np.asarray(state[0]), np.asarray(state[4])
            # a link extends about as far beyond its centre of mass as the frame is before it
            reach = max(reach, np.linalg.norm(frame - base), np.linalg.norm(com - base) + np.linalg.norm(com - frame))
        return base, float(reach)

    def render(self, q) -> np.ndarray:
        """The image of the arm at joint positions ``q`` (shape (n_dof,))."""
        for j, qj in zip(self._idx, np.asarray(q, dtype=float).tolist()):
            self._client.resetJointState(self._body, j, qj)
        _, _, rgba, _, _ = self._client.getCameraImage(self.width, self.height, self._view, self._proj,
                                                      renderer=self._p.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()

    def close(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            client.disconnect()
