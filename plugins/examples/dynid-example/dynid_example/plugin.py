"""The module named by the ``dynid`` entry point: it only lists what it contributes."""

from dynid_env.plugins import hookimpl

from .a_optimality import AOptimality
from .huber_irls import HuberIRLS


@hookimpl
def dynid_add_criteria():
    return [AOptimality]


@hookimpl
def dynid_add_estimators():
    return [HuberIRLS]
