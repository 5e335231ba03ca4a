"""dynid-env: dynamic parameter identification of robot manipulators.

Pipeline (data flows one way): model -> trajectory -> design -> experiment
(env/backend) -> processing -> estimation -> validation -> report.
See ``docs/architecture.md``.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("dynid-env")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["__version__"]

# Makes gymnasium.make("dynid_env/TorqueArm-v0") work after `import dynid_env`.
from .envs.registration import register_envs as _register_envs  # noqa: E402

_register_envs()
