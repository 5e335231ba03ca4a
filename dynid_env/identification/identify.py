r"""Identification glue: recordings + model + processing + estimator name -> :class:`IdentificationResult`.

::

    from dynid_env import paper_setup
    from dynid_env.identification.identify import identify, resolve_model
    model = resolve_model("planar2", "paper")          # the paper's 9 base parameters
    result = identify(recording, model, ProcessingSettings.paper(paper_setup.PERIOD), estimator="wls",
                      sigma2=paper_setup.SIGMA2)
    result.save_json("result.json")

The model is any :class:`~dynid_env.model.contract.LinearModel`; the result records its
:attr:`~dynid_env.model.contract.LinearModel.spec` (as a dict) and its own parameters
:attr:`~dynid_env.model.contract.LinearModel.theta` (as ``truth``).

The estimator is looked up by name in the plugin host (``ols``, ``wls``,
``cwls``, ``rls``, ``ekf`` or any third-party plugin); it receives one
:class:`~dynid_env.plugins.estimator.IdentificationData` holding the stacked matrices
*and* the time series, so no estimator is special-cased here.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dynid_env.plugins.estimator import IdentificationData

from dynid_env.errors import DynIdError, InputError, RecordingError
from dynid_env.json_safe import to_jsonable
from dynid_env.model.contract import MODEL_KINDS, LinearModel, ModelSpec
from dynid_env.paper_setup import ROBOT as PAPER_ROBOT, is_paper_robot
from dynid_env.processing.pipeline import ProcessedData, ProcessingSettings, process_recording

__all__ = ["IdentificationResult", "identify", "build_data", "resolve_model", "expand_sigma", "MODEL_KINDS",
           "RESULT_FORMAT", "ModelSpec", "default_model_kind", "nonnegative_names", "FRICTION_TERMS",
           "DEFAULT_FRICTION", "parse_friction", "friction_of", "COVARIANCES"]

RESULT_FORMAT = "dynid-env/identification-result"
#: the friction terms a model can have per joint: FV*dq, FC*sgn(dq), OFF (a constant Coulomb offset)
FRICTION_TERMS = ("viscous", "coulomb", "offset")
DEFAULT_FRICTION = ("viscous", "coulomb")
#: covariance of the estimate: the estimator's (white residuals) or autocorrelation-robust (Newey-West)
COVARIANCES = ("estimator", "robust")


def parse_friction(friction) -> tuple[str, ...]:
    """``"viscous,coulomb,offset"`` or a sequence -> the friction terms in canonical order.

    Viscous and Coulomb friction are part of every model's standard parameters (``FV``, ``FC``);
    ``offset`` adds the per-joint constant ``OFF`` (a Coulomb offset, the sensor's bias).
    """
    import difflib

    words = [w.strip() for w in (friction.split(",") if isinstance(friction, str) else friction) if w.strip()]
    for w in words:
        if w not in FRICTION_TERMS:
            close = difflib.get_close_matches(w, FRICTION_TERMS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InputError(f"unknown friction term {w!r}{hint} (known: {', '.join(FRICTION_TERMS)})")
    missing = [w for w in DEFAULT_FRICTION if w not in words]
    if missing:
        raise InputError(f"the friction model always has {' and '.join(DEFAULT_FRICTION)} terms (FV, FC); "
                         f"got {','.join(words) or 'none'}: add {','.join(missing)} (an unexcited term is "
                         "estimated near 0)")
    return tuple(w for w in FRICTION_TERMS if w in words)


def friction_of(model) -> tuple[str, ...]:
    """The friction terms of ``model`` (a RobotModel, or a model wrapping one in ``.model``)."""
    robot = model if hasattr(model, "coulomb_offset") else getattr(model, "model", None)
    return DEFAULT_FRICTION + (("offset",) if getattr(robot, "coulomb_offset", False) else ())


def default_model_kind(robot: str) -> str:
    """``"paper"`` (its 9 parameters) for the built-in planar2, ``"base"`` for any other arm."""
    return "paper" if is_paper_robot(robot) else "base"


def resolve_model(robot: str = PAPER_ROBOT, kind: str = "paper", *, tip_link: str | None = None,
                  friction=DEFAULT_FRICTION, limits: dict | None = None, beyond_tip: str | None = None,
                  payload: dict | None = None) -> LinearModel:
    """The linear model to identify: ``kind`` = ``"paper"`` (planar2's 9 parameters, paper §4.1),
    ``"base"`` (numerical base parameters of any robot) or ``"standard"`` (rank-deficient; for checks).
    ``friction`` (:func:`parse_friction`) adds the Coulomb offset ``OFF`` per joint with ``"offset"``;
    a result records it (``model["friction"]``) so that validation rebuilds the same model.

    The model's ``spec`` is ``ModelSpec(robot, kind, tip_link)`` and its ``theta`` the robot's
    nominal (URDF) parameters in that parameter set: the truth of a simulation.  ``limits`` are
    :func:`~dynid_env.model.robots.load_robot`'s overrides (e.g. ``{"velocity": {"j3": "unlimited"}}``
    for a URDF with a zero limit).
    """
    from dynid_env.model.robots import load_robot

    spec = ModelSpec(robot=str(robot), kind=kind, tip_link=tip_link, beyond_tip=beyond_tip, payload=payload)
    terms = parse_friction(friction)
    robot_model = load_robot(robot, tip_link=tip_link, coulomb_offset="offset" in terms, limits=limits,
                             beyond_tip=beyond_tip, payload=payload)
    if kind == "paper" and "offset" in terms:
        raise InputError("the paper's 9 parameters have no Coulomb offset; use kind='base' with friction "
                         "'viscous,coulomb,offset'")
    if kind == "paper":
        from dynid_env.model.planar2_paper import Planar2PaperModel

        if robot_model.n_dof != 2:
            raise InputError(f"the paper's model is for the planar 2-DOF arm; {robot!r} has {robot_model.n_dof} joints. "
                             "Use kind='base'")
        return Planar2PaperModel.for_robot(robot_model, spec=spec)
    if kind == "base":
        from dynid_env.model.base_parameters import compute_base_parameters

        return replace(compute_base_parameters(robot_model, seed=0), spec=spec)
    return replace(robot_model, spec=spec)


def nonnegative_names(model) -> list[str]:
    """Parameters physically ``>= 0`` in ``model`` (friction; the paper set's inertias p1, p3)."""
    from dynid_env.model.planar2_paper import PARAM_NAMES

    names = list(model.param_names)
    spec = getattr(model, "spec", None)  # None too for a model outside the contract
    if (spec is not None and spec.kind == "paper") or names == PARAM_NAMES:
        return ["p1", "p3", "p6", "p7", "p8", "p9"]
    return [n for n in names if n.upper().startswith(("FV", "FC"))]


def expand_sigma(sigma2, n_samples: int, n_dof: int):
    """Per-joint variances (n_dof,) -> per-row variances (n_samples*n_dof,) (sample-major); None passes."""
    if sigma2 is None:
        return None
    s = np.asarray(sigma2, dtype=float)
    if s.shape == (n_dof,):
        return np.tile(s, n_samples)
    if s.shape == (n_samples * n_dof,):
        return s
    raise InputError(f"expected sigma2 per joint, shape ({n_dof},), or per row ({n_samples * n_dof},); got {s.shape}")


def build_data(model, processed, sigma2=None) -> IdentificationData:
    """Stack one or more :class:`ProcessedData` into :class:`IdentificationData` for ``model``.

    Several recordings are concatenated: rows of ``W``, and the time series
    end to end on one continuing time axis.  Matrix estimators do not care;
    a state-space estimator (the EKF) sees a jump in the state at each
    junction, so give it one recording at a time.
    """
    items = processed if isinstance(processed, (list, tuple)) else [processed]
    if not items:
        raise InputError("no recordings given")
    n = model.n_dof
    for p in items:
        if p.n_dof != n:
            raise InputError(f"a recording has {p.n_dof} joints, the model {n}")
    q = np.vstack([p.q for p in items])
    dq = np.vstack([p.dq for p in items])
    ddq = np.vstack([p.ddq for p in items])
    tau = np.vstack([p.tau for p in items])
    t_parts, offset = [], 0.0
    for p in items:
        dt = float(np.mean(np.diff(p.t))) if p.t.size > 1 else 0.0
        t_parts.append(p.t - p.t[0] + offset)
        offset = t_parts[-1][-1] + dt
    t = np.concatenate(t_parts)
    # Each recording's regressor gets the low-pass its torque got (parallel filtering), over the
    # whole processed series of a window, so that no window edge is filtered.
    Y = np.concatenate([p.filtered_regressor(model) for p in items], axis=0)
    m = q.shape[0]
    # Physical-consistency structure (links, base map, URDF prior) for estimators that use it (issue 13).
    from dynid_env.model.consistency import standard_structure

    return IdentificationData(W=Y.reshape(m * n, -1), tau=tau.reshape(-1), Sigma=expand_sigma(sigma2, m, n),
                              param_names=tuple(model.param_names), n_dof=n, model=model, t=t, q=q, dq=dq,
                              ddq=ddq, tau_samples=tau, **standard_structure(model))


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass
class IdentificationResult:
    """What an identification produced, with everything needed to judge and redo it.

    ``theta`` (N,), ``cov`` (N, N), ``std`` and ``rel_std`` (%) per parameter,
    ``sigma2`` (n_dof,) per-joint residual variances, ``sigma2_assumed`` the
    noise variances given to the estimator (None = estimated), ``processing``
    the :class:`ProcessingSettings`, ``model`` the model's
    :class:`~dynid_env.model.contract.ModelSpec` as a dict (``{}`` for a model built by hand),
    ``truth`` the model's own parameters (its ``theta``: the truth in simulation, the URDF's
    values for a real arm), None when unknown.
    """

    estimator: str
    estimator_options: dict
    param_names: list
    theta: np.ndarray
    cov: np.ndarray
    rel_std: np.ndarray
    sigma2: np.ndarray
    processing: ProcessingSettings
    model: dict = field(default_factory=dict)
    sigma2_assumed: np.ndarray | None = None
    n_samples: int = 0
    n_periods: int = 1
    truth: np.ndarray | None = None
    extras: dict = field(default_factory=dict)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.cov), 0, None))

    def z_scores(self) -> np.ndarray | None:
        """``(theta - truth) / std`` when the truth is known."""
        if self.truth is None:
            return None
        with np.errstate(divide="ignore", invalid="ignore"):
            return (self.theta - self.truth) / self.std

    def table(self, reference: str = "truth") -> str:
        """Markdown table: name, estimate, std, relative std (%) and the model's own value of each
        parameter, headed ``reference`` -- the truth in simulation, the URDF's value on a real arm."""
        head = "| parameter | estimate | std | rel. std (%) |" + (f" {reference} |" if self.truth is not None else "")
        rule = "|---|---:|---:|---:|" + ("---:|" if self.truth is not None else "")
        rows = [head, rule]
        for i, nm in enumerate(self.param_names):
            r = f"| {nm} | {self.theta[i]:.6g} | {self.std[i]:.3g} | {self.rel_std[i]:.3g} |"
            if self.truth is not None:
                r += f" {self.truth[i]:.6g} |"
            rows.append(r)
        return "\n".join(rows)

    def to_dict(self) -> dict:
        return {
            "format": RESULT_FORMAT, "version": 1, "estimator": self.estimator,
            "estimator_options": to_jsonable(self.estimator_options), "param_names": list(self.param_names),
            "theta": [float(x) for x in self.theta], "cov": [[float(x) for x in r] for r in self.cov],
            "std": [float(x) for x in self.std], "rel_std": [_num(x) for x in self.rel_std],
            "sigma2": [float(x) for x in self.sigma2],
            "sigma2_assumed": None if self.sigma2_assumed is None else [float(x) for x in self.sigma2_assumed],
            "processing": self.processing.to_dict(), "model": dict(self.model), "n_samples": int(self.n_samples),
            "n_periods": int(self.n_periods), "truth": None if self.truth is None else [float(x) for x in self.truth],
            "extras": to_jsonable(self.extras),
        }

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "result") -> "IdentificationResult":
        """The result :meth:`to_dict` wrote; every field is checked (:func:`_checked_result`), so a
        malformed or edited result raises :class:`RecordingError` naming ``source`` and the field."""
        d = _checked_result(d, source)
        rel = np.array([np.inf if x is None else x for x in d["rel_std"]], dtype=float)
        try:
            processing = ProcessingSettings.from_dict(d["processing"])
        except DynIdError as exc:
            raise RecordingError(f"{source}: field 'processing': {exc}") from exc
        except (TypeError, ValueError, KeyError, AttributeError) as exc:
            raise RecordingError(f"{source}: field 'processing' is malformed: {type(exc).__name__}: {exc}") from exc
        return cls(
            estimator=d["estimator"], estimator_options=d.get("estimator_options") or {},
            param_names=list(d["param_names"]),
            theta=np.array(d["theta"], float), cov=np.array(d["cov"], float), rel_std=rel,
            sigma2=np.array(d["sigma2"], float), processing=processing,
            model=d.get("model") or {},
            sigma2_assumed=None if d.get("sigma2_assumed") is None else np.array(d["sigma2_assumed"], float),
            n_samples=d.get("n_samples", 0), n_periods=d.get("n_periods", 1),
            truth=None if d.get("truth") is None else np.array(d["truth"], float), extras=d.get("extras") or {},
        )

    def save_json(self, path) -> Path:
        from dynid_env.files import write_text

        return write_text(path, json.dumps(self.to_dict(), indent=2))  # atomic; creates the folder

    @classmethod
    def load_json(cls, path) -> "IdentificationResult":
        path = Path(path)
        if not path.is_file():
            raise RecordingError(f"no result file at {path}")
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise RecordingError(f"{path} is not valid JSON (truncated or corrupted?): {exc}") from exc
        except OSError as exc:
            raise RecordingError(f"cannot read the result {path}: {exc}") from exc
        return cls.from_dict(d, source=str(path))


# -- results loading (issue 14 §2): a malformed or edited result is a named error -------------------
def _checked_result(d, source: str) -> dict:
    """``d`` if it is a well-formed result dict, else a RecordingError naming ``source`` and the field.

    Refuses non-finite estimates: a NaN theta would validate to an RMS of nan with exit status 0.
    """
    from numbers import Real

    def bad(field_name: str, expected: str, got) -> RecordingError:
        text = repr(got)
        return RecordingError(f"{source}: field {field_name!r}: expected {expected}, got "
                              f"{text if len(text) <= 80 else text[:77] + '...'}")

    def numbers(key, n=None, *, finite=True, allow_none=False):
        v = d.get(key)
        ok = isinstance(v, list) and all((x is None and allow_none) or (isinstance(x, Real) and not isinstance(x, bool))
                                         for x in v)
        if not ok or (n is not None and len(v) != n):
            raise bad(key, f"a list of {n if n is not None else ''} numbers".replace("  ", " "), v)
        if finite:
            for i, x in enumerate(v):
                if x is not None and not math.isfinite(x):
                    who = f" ({names[i]})" if key in ("theta", "truth") and i < len(names) else ""
                    raise RecordingError(f"{source}: field {key!r} is {x!r} at index {i}{who}; a result must hold "
                                         "finite values (was the estimation broken, or the file edited?)")
        return v

    if not isinstance(d, dict):
        raise RecordingError(f"{source}: expected a JSON object (an identification result), got {type(d).__name__}")
    if d.get("format") != RESULT_FORMAT:
        raise RecordingError(f"{source}: not an identification result (format {d.get('format')!r}, "
                             f"expected {RESULT_FORMAT!r})")
    missing = [k for k in ("estimator", "param_names", "theta", "cov", "rel_std", "sigma2", "processing") if k not in d]
    if missing:
        raise RecordingError(f"{source}: an identification result needs the field(s) {missing}")
    if not isinstance(d["estimator"], str):
        raise bad("estimator", "the estimator's name (a string)", d["estimator"])
    names = d["param_names"]
    if not (isinstance(names, list) and names and all(isinstance(x, str) for x in names)):
        raise bad("param_names", "a non-empty list of parameter names", names)
    n = len(names)
    numbers("theta", n)
    cov = d["cov"]
    if not (isinstance(cov, list) and len(cov) == n and all(isinstance(r, list) and len(r) == n for r in cov)
            and all(isinstance(x, Real) and not isinstance(x, bool) for r in cov for x in r)):
        raise bad("cov", f"a {n} x {n} list of lists of numbers", cov)
    if any(math.isnan(x) for r in cov for x in r):
        raise RecordingError(f"{source}: field 'cov' holds NaN; a result's covariance must be numbers")
    numbers("rel_std", n, finite=False, allow_none=True)
    numbers("sigma2", finite=False)
    if d.get("sigma2_assumed") is not None:
        numbers("sigma2_assumed", finite=False)
    if d.get("truth") is not None:
        numbers("truth", n, finite=False)
    for key in ("processing", "model", "estimator_options", "extras"):
        if d.get(key) is not None and not isinstance(d[key], dict):
            raise bad(key, "a JSON object", d[key])
    for key in ("n_samples", "n_periods"):
        if key in d and not (isinstance(d[key], int) and not isinstance(d[key], bool) and d[key] >= 0):
            raise bad(key, "a whole number >= 0", d[key])
    return d


def _estimator_class(estimator, host):
    if isinstance(estimator, type):
        return estimator
    if host is None:
        from dynid_env.plugins import get_host

        host = get_host()
    return host.estimators.get(str(estimator))


def identify(recordings, model, settings: ProcessingSettings | None = None, estimator="wls", *, sigma2=None,
             estimator_options: dict | None = None, host=None, reference=None, window=None,
             covariance: str = "estimator", bandwidth: float | None = None) -> IdentificationResult:
    """Identify ``model``'s parameters from one or more recordings.

    Parameters
    ----------
    recordings : Recording, ProcessedData, or a list of them
        Raw recordings are processed with ``settings`` first.
    model : linear model (see :func:`resolve_model`)
    settings : ProcessingSettings, optional (default: no averaging, no filter, reference derivatives)
    estimator : str or Estimator class
        Plugin name (``"wls"``) or class.
    sigma2 : array_like (n_dof,), optional
        Per-joint torque-noise variances (N²m²), e.g. from :func:`dynid_env.identification.noise.characterise_noise`.
        When averaging ``K`` periods, pass the raw-sample variances: they are divided by ``K`` here.
    estimator_options : dict, optional
        Hyperparameters of the estimator.
    window : (start, end) in s, optional
        Fit only the samples with ``start <= t < end`` (either may be None).  Each
        recording is processed whole first and then sliced
        (:meth:`~dynid_env.processing.pipeline.ProcessedData.window`), so no window
        edge is filtered or differentiated; the spans used are in ``extras["windows"]``.
    covariance : {"estimator", "robust"}
        ``"robust"`` replaces the estimator's covariance (white residuals) by the
        autocorrelation-robust one of
        :func:`~dynid_env.identification.autocorrelation.autocorrelation_robust_cov`
        (``ols`` and ``wls`` only), the honest one for filtered logs and unmodelled ripple.
    bandwidth : float, optional
        Its Bartlett bandwidth in s (default
        :data:`~dynid_env.identification.autocorrelation.DEFAULT_BANDWIDTH_S`).

    Returns
    -------
    IdentificationResult
    """
    items = recordings if isinstance(recordings, (list, tuple)) else [recordings]
    if settings is None:
        settings = ProcessingSettings(average=False, cutoff_hz=None)
    if covariance not in COVARIANCES:
        raise InputError(f"covariance must be one of {COVARIANCES}, got {covariance!r}")
    if window is not None and any(r.settings.average if isinstance(r, ProcessedData) else settings.average
                                  for r in items):
        raise InputError("a time window needs recordings processed without period averaging (average=False)")
    processed = [r if isinstance(r, ProcessedData) else process_recording(r, settings, reference=reference)
                 for r in items]
    if window is not None:
        processed = [p.window(*window) for p in processed]
    n_periods = min(p.n_periods for p in processed)
    s2 = None
    if sigma2 is not None:
        s2 = np.asarray(sigma2, dtype=float)
        if s2.shape != (model.n_dof,):
            raise InputError(f"expected sigma2 per joint of shape ({model.n_dof},), got {s2.shape}")
        if not np.all(np.isfinite(s2)) or np.any(s2 <= 0):
            raise InputError(f"sigma2 must hold positive torque-noise variances (N²m²) per joint, got {s2.tolist()}")
        # Averaging K periods divides the white-noise variance by K.
        s2_rows = np.concatenate([np.tile(s2 / p.n_periods, p.n_samples) for p in processed])
    else:
        s2_rows = None
    data = build_data(model, processed, s2_rows)
    cls = _estimator_class(estimator, host)
    options = dict(estimator_options or {})
    # Estimators that take physical sign constraints get the model's unless told otherwise.
    if "nonnegative" in getattr(cls, "_defaults", {}) and "nonnegative" not in options:
        options["nonnegative"] = nonnegative_names(model)
    est = cls(**options).fit(data)
    extras = {}
    spreads = [p.tau_spread for p in processed if p.tau_spread is not None]
    if spreads:
        # Per-period scatter of the torque (std over periods, averaged over samples): a
        # direct, model-free look at the sensor noise and at period-to-period repeatability.
        extras["tau_period_spread"] = np.mean(np.vstack(spreads), axis=0).tolist()
        extras["q_period_spread"] = np.mean(np.vstack([p.q_spread for p in processed if p.q_spread is not None]),
                                            axis=0).tolist()
    for attr in ("run_time_", "active_constraints_", "status_"):
        if hasattr(est, attr):
            extras[attr.rstrip("_")] = getattr(est, attr)
    if not processed[0].settings.average:
        extras["windows"] = {"spans": [list(p.span) for p in processed], "trimmed": processed[0].trimmed}
    cov, rel_std = est.cov_, est.rel_std_
    if covariance == "robust":
        cov = _robust_cov(cls.name, est, data, processed, bandwidth)
        with np.errstate(divide="ignore"):
            rel_std = 100.0 * np.sqrt(np.clip(np.diag(cov), 0, None)) / np.abs(est.theta_)
        extras["covariance"] = {"kind": "robust", "bandwidth_s": float(_bandwidth_s(bandwidth)),
                                "std_estimator": np.sqrt(np.clip(np.diag(est.cov_), 0, None)).tolist()}
    return IdentificationResult(
        estimator=cls.name, estimator_options=options, param_names=list(data.param_names), theta=est.theta_,
        cov=cov, rel_std=rel_std, sigma2=est.sigma2_, processing=processed[0].settings,
        model=_spec_dict(model), sigma2_assumed=s2, n_samples=data.n_samples,
        n_periods=n_periods, truth=_own_theta(model), extras=extras,
    )


def _bandwidth_s(bandwidth) -> float:
    from dynid_env.identification.autocorrelation import DEFAULT_BANDWIDTH_S

    return DEFAULT_BANDWIDTH_S if bandwidth is None else float(bandwidth)


def _robust_cov(name: str, est, data, processed, bandwidth) -> np.ndarray:
    from dynid_env.identification.autocorrelation import autocorrelation_robust_cov

    if name not in ("ols", "wls"):
        raise InputError(f"covariance='robust' is for the least-squares estimators ols and wls, not {name!r}")
    weights = None
    if name == "wls":
        sig = data.Sigma if data.Sigma is not None else np.tile(est.sigma2_, data.n_samples)
        if np.ndim(sig) != 1:
            raise InputError("covariance='robust' needs per-row noise variances, not a full Sigma matrix")
        weights = 1.0 / np.asarray(sig, dtype=float)
    dt = float(np.mean(np.diff(processed[0].t)))
    residuals = np.asarray(data.tau) - np.asarray(data.W) @ est.theta_
    return autocorrelation_robust_cov(data.W, residuals, n_dof=data.n_dof, weights=weights,
                                      bandwidth=int(round(_bandwidth_s(bandwidth) / dt)),
                                      segments=[p.n_samples for p in processed])


def _spec_dict(model) -> dict:
    spec = getattr(model, "spec", None)  # a model outside the LinearModel contract has none
    if spec is None:
        return {}
    d = spec.to_dict()
    terms = friction_of(model)
    if terms != DEFAULT_FRICTION:  # results of the default model stay as they were
        d["friction"] = list(terms)
    return d


def _own_theta(model):
    theta = getattr(model, "theta", None)  # idem
    return None if theta is None else np.array(theta, dtype=float)
