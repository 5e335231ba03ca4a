"""The comparison-suite file (TOML): schema, defaults and validation.

Every key is documented in ``docs/compare.md``; an unknown key, a wrong type
or an impossible value is an :class:`~dynid_env.errors.InputError` that names
the key path (``noise.variances[1]``), what was expected and what came.
The defaults are the paper's setup (:mod:`dynid_env.paper_setup`).

Deprecated keys still read for one release: ``noise.levels`` (now ``noise.variances``).
:func:`load_suite` and :meth:`SuiteSpec.from_dict` append one sentence per deprecated key
to ``notes`` when given (library code does not print; ``dynid compare`` shows them).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from dynid_env import paper_setup
from dynid_env.errors import InputError

__all__ = ["SCHEMA_VERSION", "DEPRECATED_KEYS", "PluginChoice", "SuiteSpec", "load_suite"]

SCHEMA_VERSION = 1
#: old key path -> new key path, still read for one release
DEPRECATED_KEYS = {"noise.levels": "noise.variances"}


def _fail(path: str, expected: str, got) -> InputError:
    return InputError(f"suite: {path}: expected {expected}, got {got!r}")


def _check_keys(table: dict, allowed: dict, path: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, list(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            where = f"{path}.{key}" if path else key
            raise InputError(f"suite: unknown key {where!r}{hint} (known: {', '.join(sorted(allowed))})")


def _get(table: dict, key: str, kind, default, path: str):
    value = table.get(key, default)
    where = f"{path}.{key}" if path else key
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise _fail(where, kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind), value)
    return value


def _variances(value, path: str) -> list[float]:
    if not isinstance(value, list) or not value or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise _fail(path, "a list of per-joint torque-noise variances (N^2 m^2)", value)
    if any(v <= 0 for v in value):
        raise _fail(path, "variances > 0", value)
    return [float(v) for v in value]


@dataclass(frozen=True)
class PluginChoice:
    """A criterion or estimator by registered name, with its options; ``label`` names it in tables."""

    name: str
    options: dict = field(default_factory=dict)
    label: str = ""

    @property
    def key(self) -> str:
        return self.label or (self.name if not self.options else f"{self.name}({','.join(f'{k}={v}' for k, v in sorted(self.options.items()))})")


@dataclass(frozen=True)
class SuiteSpec:
    """A validated comparison suite.  Build it with :func:`load_suite` or :meth:`from_dict`."""

    name: str
    robot: str = paper_setup.ROBOT
    model: str = "paper"              # "paper" (planar2's 9 parameters) or "base" (numerical base parameters)
    harmonics: int = paper_setup.N_HARMONICS
    period: float = paper_setup.PERIOD
    rate: float = paper_setup.RATE
    starts: int = 1
    design_sigma: tuple = ()          # per-joint variances used by F2-type criteria during design
    criteria: tuple = ()
    estimators: tuple = ()
    levels: tuple = ()                # true per-joint noise variances of the simulated torques (noise.variances)
    assumed: tuple = ("true",)        # Sigma given to the estimators: "true" or per-joint variances
    source: str = "model"             # "model": torques from the model itself; "pybullet": simulated arm
    periods: int = 1
    trials: int = 10
    seed: int = 0
    output: str = ""
    baseline: str = ""                # "criterion+estimator" the report compares with ([report] baseline)

    @classmethod
    def from_dict(cls, doc: dict, *, source_path: str | None = None, notes: list | None = None) -> "SuiteSpec":
        """Validate a parsed suite document; a deprecated key appends one sentence to ``notes``."""
        top = {"name": str, "robot": str, "model": str, "seed": int, "trajectory": dict, "design": dict,
               "criteria": list, "estimators": list, "noise": dict, "data": dict, "output": dict, "report": dict, "schema": int}
        _check_keys(doc, top, "")
        schema = _get(doc, "schema", int, SCHEMA_VERSION, "")
        if schema != SCHEMA_VERSION:
            raise _fail("schema", f"{SCHEMA_VERSION}", schema)
        name = _get(doc, "name", str, Path(source_path).stem if source_path else "suite", "")
        model = _get(doc, "model", str, "paper", "")
        if model not in ("paper", "base"):
            raise _fail("model", "'paper' or 'base'", model)
        traj = doc.get("trajectory", {})
        _check_keys(traj, {"harmonics": 1, "period": 1, "rate": 1}, "trajectory")
        design = doc.get("design", {})
        _check_keys(design, {"starts": 1, "sigma": 1}, "design")
        noise = doc.get("noise", {})
        _check_keys(noise, {"variances": 1, "levels": 1, "assumed": 1}, "noise")
        data = doc.get("data", {})
        _check_keys(data, {"source": 1, "periods": 1, "trials": 1}, "data")
        out = doc.get("output", {})
        _check_keys(out, {"dir": 1}, "output")
        report = doc.get("report", {})
        _check_keys(report, {"baseline": 1}, "report")

        def choices(kind: str) -> tuple:
            items = doc.get(kind)
            if not isinstance(items, list) or not items:
                raise _fail(kind, f"a non-empty array of tables like [[{kind}]] name = \"...\"", items)
            outl, seen = [], set()
            for i, item in enumerate(items):
                where = f"{kind}[{i}]"
                if not isinstance(item, dict):
                    raise _fail(where, "a table with a 'name'", item)
                _check_keys(item, {"name": 1, "options": 1, "label": 1}, where)
                choice = PluginChoice(_get(item, "name", str, None, where) if "name" in item else _missing(where + ".name"),
                                      dict(_get(item, "options", dict, {}, where)), _get(item, "label", str, "", where))
                if choice.key in seen:
                    raise InputError(f"suite: {where}: {choice.key!r} appears twice; give one of them a distinct 'label'")
                seen.add(choice.key)
                outl.append(choice)
            return tuple(outl)

        key = "variances"
        if "levels" in noise:
            if "variances" in noise:
                raise InputError("suite: noise: give noise.variances only (noise.levels is its deprecated "
                                 "old name), got both")
            key = "levels"
            if notes is not None:
                notes.append(f"suite key noise.levels is deprecated, use {DEPRECATED_KEYS['noise.levels']} "
                             "(same value; the old key goes in the next release)")
        levels_raw = noise.get(key, [list(paper_setup.SIGMA2)])
        if not isinstance(levels_raw, list) or not levels_raw:
            raise _fail(f"noise.{key}", "a non-empty list of per-joint variance lists", levels_raw)
        levels = tuple(tuple(_variances(v, f"noise.{key}[{i}]")) for i, v in enumerate(levels_raw))
        assumed_raw = noise.get("assumed", ["true"])
        if not isinstance(assumed_raw, list) or not assumed_raw:
            raise _fail("noise.assumed", "a non-empty list of \"true\" or per-joint variance lists", assumed_raw)
        assumed = tuple("true" if a == "true" else tuple(_variances(a, f"noise.assumed[{i}]")) for i, a in enumerate(assumed_raw))
        design_sigma = tuple(_variances(design.get("sigma", list(levels[0])), "design.sigma"))
        source = _get(data, "source", str, "model", "data")
        if source not in ("model", "pybullet"):
            raise _fail("data.source", "'model' or 'pybullet'", source)
        spec = cls(
            name=name, robot=_get(doc, "robot", str, paper_setup.ROBOT, ""), model=model,
            harmonics=_get(traj, "harmonics", int, paper_setup.N_HARMONICS, "trajectory"),
            period=_get(traj, "period", float, paper_setup.PERIOD, "trajectory"),
            rate=_get(traj, "rate", float, paper_setup.RATE, "trajectory"), starts=_get(design, "starts", int, 1, "design"),
            design_sigma=design_sigma, criteria=choices("criteria"), estimators=choices("estimators"),
            levels=levels, assumed=assumed, source=source, periods=_get(data, "periods", int, 1, "data"),
            trials=_get(data, "trials", int, 10, "data"), seed=_get(doc, "seed", int, 0, ""),
            output=_get(out, "dir", str, "", "output"), baseline=_get(report, "baseline", str, "", "report"),
        )
        for key, low in (("trajectory.harmonics", spec.harmonics), ("design.starts", spec.starts),
                         ("data.periods", spec.periods), ("data.trials", spec.trials)):
            if low < 1:
                raise _fail(key, "an integer >= 1", low)
        if spec.period <= 0 or spec.rate <= 0:
            raise _fail("trajectory.period/rate", "positive numbers", (spec.period, spec.rate))
        if spec.baseline:
            spec.split_baseline()
        return spec

    def split_baseline(self, text: str | None = None) -> tuple[str, str]:
        """``(criterion key, estimator key)`` of ``[report] baseline = "CRITERION+ESTIMATOR"``;
        without one: the first criterion with ``wls`` (else with the first estimator)."""
        crits, ests = [c.key for c in self.criteria], [e.key for e in self.estimators]
        text = self.baseline if text is None else text
        if not text:
            return crits[0], ("wls" if "wls" in ests else ests[0])
        # keys may themselves hold '+' (options, labels): try every split
        for i, ch in enumerate(text):
            if ch == "+" and text[:i] in crits and text[i + 1:] in ests:
                return text[:i], text[i + 1:]
        pairs = [f"{c}+{e}" for c in crits for e in ests]
        close = difflib.get_close_matches(text, pairs, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise _fail("report.baseline", f"'CRITERION+ESTIMATOR' of this suite (e.g. {pairs[0]!r}){hint}", text)

    @property
    def n_cells(self) -> int:
        """Number of cells (designs + estimates), counted without listing them."""
        return len(self.criteria) * (1 + len(self.levels) * self.trials * len(self.estimators) * len(self.assumed))

    @classmethod
    def from_normalized(cls, d: dict) -> "SuiteSpec":
        """Inverse of :meth:`to_dict` (already validated; used by worker processes)."""
        d = dict(d)
        d["criteria"] = tuple(PluginChoice(**c) for c in d["criteria"])
        d["estimators"] = tuple(PluginChoice(**e) for e in d["estimators"])
        d["levels"] = tuple(tuple(v) for v in d["levels"])
        d["assumed"] = tuple(a if a == "true" else tuple(a) for a in d["assumed"])
        d["design_sigma"] = tuple(d["design_sigma"])
        return cls(**d)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["criteria"] = [asdict(c) for c in self.criteria]
        d["estimators"] = [asdict(e) for e in self.estimators]
        return d

    def fingerprint(self) -> str:
        """Hash of everything that determines the results (not the output folder)."""
        d = self.to_dict()
        d.pop("output")
        d.pop("baseline")  # the report's reference changes no result
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _missing(path: str):
    raise InputError(f"suite: {path} is required")


def load_suite(path, *, notes: list | None = None) -> SuiteSpec:
    """Read and validate a suite TOML file; deprecated keys append one sentence each to ``notes``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"suite file not found: {str(path)!r}")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"suite: {path}: not valid TOML ({exc})") from exc
    return SuiteSpec.from_dict(doc, source_path=str(path), notes=notes)
