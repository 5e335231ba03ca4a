"""Example dynid-env plugin: A-optimality criterion and Huber IRLS estimator."""

from .a_optimality import AOptimality
from .huber_irls import HuberIRLS

__all__ = ["AOptimality", "HuberIRLS"]
