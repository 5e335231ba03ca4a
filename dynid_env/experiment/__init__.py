"""Stage 4, experiments: tracking controllers, the experiment runner, recordings (the data
format every later stage reads) and the safety supervisor between a loop and any backend.

The runner and the supervisor work against the :class:`dynid_env.plugins.backend.Backend`
contract only; concrete arms are in :mod:`dynid_env.backends`.
"""

__all__ = []
