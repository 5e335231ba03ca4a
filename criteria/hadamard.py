"""Jingfu et al.'s criterion from Hadamard's inequality."""

from __future__ import annotations

import numpy as np

from dynid_env.plugins.criterion import Criterion

from dynid_env.criteria._linalg import as_w, neg_logdet_and_grad

__all__ = ["Hadamard"]


class Hadamard(Criterion):
    r"""Hadamard-inequality criterion (Table 1 row 6, Jingfu et al.).

    For the information matrix :math:`A = W^T W` Hadamard's inequality gives
    :math:`\det A \le \prod_g A_{gg}` with equality iff the columns of ``W`` are
    orthogonal.  This criterion is the log of the gap:

    .. math:: F(W) = \sum_{g=1}^{N_b} \log \lVert W_{:,g}\rVert_2^2 - \log\det(W^T W) \;\ge 0

    Lower is better, 0 means orthogonal columns.  It is invariant to column
    scaling, so it measures how far the excitation is from decoupling the
    parameters, whatever their units.  (The paper's printed
    :math:`1/\prod_g F_g^s` is not defined there; we implement this
    scale-free reading of Jingfu's idea and document it.)  ``Sigma`` is
    ignored.  Gradient: :math:`2\,W\,\mathrm{diag}(1/A_{gg}) - 2\,W A^{-1}`.
    """

    name = "hadamard"
    aliases = ("jingfu",)
    summary = "sum log ||W_g||^2 - log det(W^T W) >= 0 (Hadamard inequality, Jingfu)"

    def evaluate(self, W, *, Sigma=None) -> float:
        W = as_w(W)
        nld, _ = neg_logdet_and_grad(W, None, False)
        if not np.isfinite(nld):
            return float("inf")
        return float(np.sum(np.log(np.sum(W * W, axis=0))) + nld)

    def gradient(self, W, *, Sigma=None):
        W = as_w(W)
        nld, g = neg_logdet_and_grad(W, None, True)
        if not np.isfinite(nld):
            return g
        return 2.0 * W / np.sum(W * W, axis=0) + g
