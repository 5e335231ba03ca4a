"""Exceptions raised by dynid-env (re-exported from :mod:`plugins.errors`)."""

from plugins.errors import *  # noqa: F401,F403
from plugins.errors import __all__  # noqa: F401
