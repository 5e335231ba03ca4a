"""Shared base of the weighted-sum criteria: ``omega1 * cond(W) + omega2 * <second term>`` (private)."""

from __future__ import annotations

import math

from dynid_env.plugins.criterion import Criterion, check_option


class WeightedCondition(Criterion):
    """Hyperparameters ``omega1``, ``omega2`` (default 1), each a finite number ``>= 0``."""

    defaults = {"omega1": 1.0, "omega2": 1.0}

    def _validate(self) -> None:
        for key in ("omega1", "omega2"):
            v = self.options[key]
            check_option(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0,
                         f"expected {key} >= 0 for criterion {self.name!r}, got {v!r}")
