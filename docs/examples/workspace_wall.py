"""A third-party workspace constraint (docs/plugins.md): the tip stays on the near side of a wall.

Run by tests/plugins/test_workspace_docs_example.py.  In a package, the hook function below is
named by an entry point of the group ``dynid`` instead of ``host.register``.
"""

from __future__ import annotations

import numpy as np

from dynid_env.model.kinematics import link_frames
from dynid_env.plugins import PluginHost, hookimpl
from dynid_env.plugins.checks_workspace import check_workspace_constraint
from dynid_env.plugins.workspace import WorkspaceConstraint


class Wall(WorkspaceConstraint):
    """The last link's origin on the near side of the plane x = x_max (base frame).

    .. math:: c(q) = x_{max} - x_{tip}(q) \\ge 0   (metres; >= 0 allowed)
    """

    name = "wall"
    summary = "the last link's origin at x <= x_max (m)"
    defaults = {"x_max": 0.5}

    @property
    def labels(self):
        return ["the tip"]

    def clearance(self, q):
        # link_frames is complex-safe; so is a difference: the optimiser's complex step passes through
        return self.x_max - link_frames(self.model, q)[1][:, -1, :1]


@hookimpl
def dynid_add_workspace_constraints():
    return [Wall]


def main():
    from types import SimpleNamespace

    from dynid_env.model.robots import load_robot

    host = PluginHost(autoload=False)            # the built-ins, and this hook registered by hand
    host.register(SimpleNamespace(dynid_add_workspace_constraints=dynid_add_workspace_constraints), "wall-example")
    print("workspace constraints:", ", ".join(host.workspace_constraints.names()))
    robot = load_robot("planar2")
    check_workspace_constraint(Wall(x_max=0.1), robot, allowed=np.array([[np.pi / 2, 0.0]]),
                               violating=np.array([[-np.pi / 2, 0.0]]))
    print("Wall passes check_workspace_constraint")
    return host


if __name__ == "__main__":
    main()
