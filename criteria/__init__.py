"""Built-in excitation-design criteria (one module each; lower is better for all).

=================  ======  ==============================================================
name               alias   value
=================  ======  ==============================================================
``armstrong``              1/lambda_min(W^T W)                                (Armstrong)
``cond``           F1      cond(W) = sigma_max/sigma_min                (Gautier-Khalil)
``gautier_khalil``         omega1 cond(W) + omega2 max/min column norm  (Gautier-Khalil)
``presse_gautier``         omega1 cond(W) + omega2/lambda_min(W^T W)    (Pressé-Gautier)
``dopt``           F2      -log det(W^T Sigma^-1 W)                     (D-optimality)
``hadamard``               sum log||W_g||^2 - log det(W^T W)            (Jingfu et al.)
``goal_attainment`` F3     min gamma s.t. F_i - w_i gamma <= F_i*       (Miguel et al.)
``cond_dopt``      F4      min cond(W) s.t. F2 <= omega2                (the paper)
=================  ======  ==============================================================

They are registered via the entry point ``criteria = "dynid_env.criteria._plugin"``.
"""

from dynid_env.criteria.armstrong import Armstrong
from dynid_env.criteria.condition import Condition
from dynid_env.criteria.cond_dopt import CondDOptimality
from dynid_env.criteria.d_optimality import DOptimality
from dynid_env.criteria.gautier_khalil import GautierKhalil
from dynid_env.criteria.goal_attainment import GoalAttainment
from dynid_env.criteria.hadamard import Hadamard
from dynid_env.criteria.presse_gautier import PresseGautier

#: Table 1 order of the paper, then F4.
BUILTIN_CRITERIA = (Armstrong, Condition, GautierKhalil, PresseGautier, DOptimality, Hadamard,
                    GoalAttainment, CondDOptimality)

__all__ = [c.__name__ for c in BUILTIN_CRITERIA] + ["BUILTIN_CRITERIA"]
