"""F2: D-optimality, minus the log-determinant of the Fisher information (Swevers et al.)."""

from __future__ import annotations

from dynid_env.plugins.criterion import Criterion

from dynid_env.criteria._linalg import as_w, neg_logdet_and_grad

__all__ = ["DOptimality"]


class DOptimality(Criterion):
    r"""D-optimality (paper Table 1 row 5, the paper's F2).

    .. math:: F_2(W) = -\log\det(W^T \Sigma^{-1} W)

    Lower is better (a smaller confidence-ellipsoid volume of the ML estimate).
    The paper prints :math:`-\log(\det(F^T\Sigma^{-1}F)^{-1})`; its values only fit
    the form above.  ``Sigma``: per-row variances (1-D) or a full matrix (2-D);
    ``None`` means identity.  Gradient: :math:`-2\,\Sigma^{-1} W (W^T\Sigma^{-1}W)^{-1}`.
    A singular information matrix gives ``+inf``.
    """

    name = "dopt"
    aliases = ("F2", "d_optimality")
    needs_sigma = True
    summary = "-log det(W^T Sigma^-1 W) (F2, D-optimality, Swevers)"

    def evaluate(self, W, *, Sigma=None) -> float:
        return neg_logdet_and_grad(as_w(W), Sigma, False)[0]

    def gradient(self, W, *, Sigma=None):
        return neg_logdet_and_grad(as_w(W), Sigma, True)[1]
