"""F2: D-optimality, minus the log-determinant of the Fisher information (Swevers et al.)."""

from __future__ import annotations

import math

import numpy as np

from dynid_env.plugins.criterion import Criterion, check_option

from dynid_env.criteria._linalg import RANK_TOL, as_w, info_matrix, neg_logdet_and_grad

__all__ = ["DOptimality", "RidgeDOptimality", "RELAXATION_RIDGE"]

#: the ridge of the relaxed D-optimality the excitation design searches with first (docs/design.md)
RELAXATION_RIDGE = 3.0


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

    def relaxation(self) -> "RidgeDOptimality":
        """The easier criterion the design's first search stage uses: :class:`RidgeDOptimality`."""
        return RidgeDOptimality(ridge=RELAXATION_RIDGE)


class RidgeDOptimality(Criterion):
    r"""D-optimality with a relative ridge: the relaxation :class:`DOptimality` designs start with.

    .. math:: F(W) = -\log\det\big(A + \lambda\,\mathrm{Diag}(A)\big),\qquad A = W^T\Sigma^{-1}W

    Scale-free (a column's units cancel, as in F2).  With :math:`D = \mathrm{Diag}(A)` and
    :math:`\mu_k` the eigenvalues of the correlation-like :math:`D^{-1/2}AD^{-1/2}` (they sum to
    :math:`N_b`), :math:`F = -\sum_g \log A_{gg} - \sum_k \log(\mu_k + \lambda)`: at
    ``ridge = 0`` it is F2, for a large ridge it tends to :math:`-\sum_g \log A_{gg}` (excite
    every column, whatever their correlation).  In between it weighs the poorly excited
    directions less than F2 does, which smooths F2's landscape: the excitation design searches
    with it first and finishes with F2 (kuka_iiwa, 48 starts: the median from -531 to -539 and
    27 of 48 starts in the best basin against none, docs/design.md).  Not registered as a criterion of its own: it is finite where F2 is +inf (a
    duplicated column scores as strongly correlated, not as infinitely bad), which is what lets a
    search cross such points, and what makes it unfit to rank designs by.  A zero column gives +inf.
    Gradient: :math:`-2\,\Sigma^{-1}W\,\big(B^{-1} + \lambda\,\mathrm{Diag}(B^{-1})\big)` with
    :math:`B = A + \lambda\,\mathrm{Diag}(A)`.
    """

    name = "dopt_ridge"
    defaults = {"ridge": RELAXATION_RIDGE}
    needs_sigma = True
    summary = "-log det(A + ridge Diag(A)), A = W^T Sigma^-1 W (relaxed D-optimality)"

    def _validate(self) -> None:
        v = self.options["ridge"]
        check_option(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0,
                     f"expected ridge >= 0 for criterion {self.name!r}, got {v!r}")

    def _factor(self, W, Sigma):
        """``(L, s, SiW)``: the Cholesky factor of the correlation-scaled ``C + ridge I`` and the column
        scales ``s = sqrt(diag A)`` (``B = diag(s) (C + ridge I) diag(s)``, so the ridge keeps ``L`` well
        conditioned whatever the columns' units); ``L`` None when ``B`` is singular."""
        A, SiW = info_matrix(as_w(W), Sigma)
        a = np.diag(A)
        if not a.min() > 0.0:  # a zero column; the units of the others do not matter
            return None, None, SiW
        s = np.sqrt(a)
        R = A / np.outer(s, s) + self.ridge * np.eye(a.shape[0])
        try:
            L = np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            return None, None, SiW
        if np.diag(L).min() <= math.sqrt(RANK_TOL):
            return None, None, SiW
        return L, s, SiW

    def evaluate(self, W, *, Sigma=None) -> float:
        L, s, _ = self._factor(W, Sigma)
        return math.inf if L is None else -2.0 * float(np.sum(np.log(s)) + np.sum(np.log(np.diag(L))))

    def gradient(self, W, *, Sigma=None):
        L, s, SiW = self._factor(W, Sigma)
        if L is None:
            return np.zeros_like(SiW)
        import scipy.linalg

        Rinv = scipy.linalg.cho_solve((L, True), np.eye(L.shape[0]))
        Binv = Rinv / np.outer(s, s)
        return -2.0 * SiW @ (Binv + self.ridge * np.diag(np.diag(Binv)))
