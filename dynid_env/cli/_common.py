"""The options every ``dynid`` sub-command spells the same way (docs/cli.md).

* ``-r/--robot ROBOT`` (built-in name or URDF path) and ``--tip-link LINK``;
* ``-o/--out PATH``, the file or folder a command writes;
* ``--noise-var V[,V...]`` (per-joint torque-noise variances, N^2 m^2) or ``--noise-std S[,S...]``
  (standard deviations, N m): one value serves every joint, else one per joint; ``paper`` is the
  paper's :data:`dynid_env.paper_setup.SIGMA2`; ``off`` (zero noise) where a command allows it;
* ``--seed N``.

The spellings of earlier releases (positional robot, ``--sigma``, ``--sigma2``, ``--noise``,
``--output``, design's ``-o KEY=VALUE``) still parse to the same values for one release; they are
hidden from ``--help`` and print one deprecation line on stderr naming the new spelling.  That
line is not a Python warning: the command line talks to a person, and a warning would be lost
(or, under ``-W error``, be fatal) for a spelling that still works.
"""

from __future__ import annotations

import argparse
import math
import sys

from dynid_env import paper_setup
from dynid_env.errors import InputError

__all__ = [
    "add_robot_options", "robot_options", "parse_payload", "model_of_result", "add_output_option", "add_noise_options", "add_seed_option",
    "parse_noise_level", "noise_variances", "announce_deprecated", "limit_overrides",
]

ROBOT_HELP = ("built-in robot name (planar2, kuka_iiwa, franka_panda, xarm6, z1_like, so100_like) "
              "or a URDF path")
_SEEN = "_dynid_deprecated"  # namespace attribute: the old spellings already announced


def announce_deprecated(namespace, old: str, new: str) -> None:
    """Print one line on stderr saying ``old`` is deprecated in favour of ``new`` (once per parse)."""
    seen = getattr(namespace, _SEEN, None)
    if seen is None:
        seen = set()
        setattr(namespace, _SEEN, seen)
    if old in seen:
        return
    seen.add(old)
    print(f"dynid: warning: {old} is deprecated, use {new} (the old spelling goes in the next release)",
          file=sys.stderr)


class _Deprecated(argparse.Action):
    """A hidden old spelling: announces ``new`` and stores ``convert(values)`` in ``dest``."""

    def __init__(self, option_strings, dest, *, new: str, old: str | None = None, convert=None, **kw):
        kw.setdefault("help", argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kw)
        self.new, self.old, self.convert = new, old, convert

    def __call__(self, parser, namespace, values, option_string=None):
        announce_deprecated(namespace, self.old or option_string, self.new)
        setattr(namespace, self.dest, self.convert(values) if self.convert else values)


class _RobotOption(argparse.Action):
    """``-r/--robot``: a second, different robot (also through the old positional) is an error."""

    def __call__(self, parser, namespace, values, option_string=None):
        before = getattr(namespace, self.dest, None)
        if before is not None and before != values:
            raise argparse.ArgumentError(self, f"two robots given: {before!r} and {values!r}")
        setattr(namespace, self.dest, values)


class _LegacyRobot(argparse.Action):
    """The positional ROBOT of earlier releases (design, model)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if values is None:  # argparse calls an absent optional positional with its default
            return
        announce_deprecated(namespace, "the positional ROBOT", "-r/--robot ROBOT")
        before = getattr(namespace, "robot", None)
        if before is not None and before != values:
            raise argparse.ArgumentError(self, f"two robots given: {before!r} and {values!r}")
        namespace.robot = values


def add_robot_options(parser, *, default_help: str, positional_alias: bool = False, limits: bool = False) -> None:
    """``-r/--robot ROBOT`` and ``--tip-link LINK`` (both default to ``None``: each command says what
    it falls back on in ``default_help``); ``positional_alias`` keeps the old positional ROBOT;
    ``limits`` adds ``--limit KIND[:JOINT]=VALUE`` (read with :func:`limit_overrides`)."""
    if limits:
        parser.add_argument("--limit", metavar="KIND[:JOINT]=VALUE", action="append", default=None,
                            help="override a limit of the robot: KIND is velocity, effort, acceleration, lower or "
                                 "upper, JOINT a joint name (all joints if left out), VALUE a number or 'unlimited'; "
                                 "e.g. --limit velocity:j3=unlimited (repeatable; docs/robots.md)")
    if positional_alias:
        parser.add_argument("legacy_robot", nargs="?", default=None, action=_LegacyRobot, help=argparse.SUPPRESS)
    parser.add_argument("-r", "--robot", metavar="ROBOT", default=None, action=_RobotOption,
                        help=f"{ROBOT_HELP} [{default_help}]")
    parser.add_argument("--tip-link", metavar="LINK", default=None,
                        help="last link of the chain, for branching URDFs (other branches are locked)")
    parser.add_argument("--beyond-tip", choices=("merge", "drop"), default=None,
                        help="what to do with links beyond --tip-link: merge them into the last link (a mounted "
                             "hand or tool) or drop them (not on the arm); required when there are any")
    parser.add_argument("--payload", metavar="M[,X,Y,Z[,IXX,IYY,IZZ[,IXY,IXZ,IYZ]]]", default=None,
                        help="a rigid payload on the tip link: mass (kg), CoM in the tip frame (m), inertia about "
                             "the CoM (kg m^2)")


def parse_payload(text: str | None) -> dict | None:
    """``--payload M[,X,Y,Z[,IXX,IYY,IZZ[,IXY,IXZ,IYZ]]]`` as :func:`~dynid_env.model.robots.load_robot`'s dict."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"--payload: expected comma-separated numbers (mass[,x,y,z[,ixx,iyy,izz[,ixy,ixz,iyz]]]), "
                         f"got {text!r}") from None
    if len(values) not in (1, 4, 7, 10):
        raise InputError(f"--payload: expected 1, 4, 7 or 10 numbers (mass, CoM, inertia), got {len(values)} ({text!r})")
    out = {"mass": values[0]}
    if len(values) >= 4:
        out["com"] = values[1:4]
    if len(values) >= 7:
        out["inertia"] = values[4:]
    return out


def robot_options(args, recorded: dict | None = None) -> dict:
    """``tip_link``, ``beyond_tip`` and ``payload`` for :func:`~dynid_env.model.robots.load_robot` from the
    command line, falling back on ``recorded`` (a recording's or result's record of them)."""
    recorded = recorded or {}
    payload = parse_payload(getattr(args, "payload", None))
    return {"tip_link": args.tip_link or recorded.get("tip_link"),
            "beyond_tip": getattr(args, "beyond_tip", None) or recorded.get("beyond_tip"),
            "payload": payload if payload is not None else recorded.get("payload")}


class _OutOrDesignOption(argparse.Action):
    """``-o`` of ``dynid design``: the output, except ``-o KEY=VALUE`` (the old ``--option``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if option_string == "-o" and "=" in values:
            announce_deprecated(namespace, "-o KEY=VALUE", "--option KEY=VALUE")
            items = list(getattr(namespace, "option", None) or [])
            namespace.option = items + [values]
            return
        setattr(namespace, self.dest, values)


def add_output_option(parser, default, help: str, *, type=None, old_output: bool = False,
                      option_in_o: bool = False) -> None:
    """``-o/--out PATH`` into ``args.out``.  ``old_output`` keeps the hidden ``--output``;
    ``option_in_o`` makes ``-o KEY=VALUE`` the deprecated design ``--option``."""
    kw = {"type": type} if type is not None else {}
    action = _OutOrDesignOption if option_in_o else "store"
    parser.add_argument("-o", "--out", dest="out", default=default, metavar="PATH", action=action, help=help, **kw)
    if old_output:
        parser.add_argument("--output", dest="out", action=_Deprecated, new="-o/--out", **kw)


def add_seed_option(parser, help: str, default: int = 0) -> None:
    parser.add_argument("--seed", type=int, default=default, help=f"{help} [{default}]")


def _comma_join(values) -> str:
    return ",".join(v.strip(",") for v in values)


def add_noise_options(parser, *, default_help: str, off: bool = False,
                      old: tuple[str, ...] = ()):
    """``--noise-var`` / ``--noise-std`` (mutually exclusive) into ``args.noise_var`` /
    ``args.noise_std`` as text, read with :func:`noise_variances`.  ``old`` lists the hidden old
    spellings this command had: ``--sigma`` and ``--sigma2`` (variances, space or comma lists),
    ``--noise`` (standard deviations).  Returns the group, so a command can add another source."""
    paper = ",".join(f"{v:g}" for v in paper_setup.SIGMA2)
    words = f"'paper' (the paper's {paper})" + (", 'off'" if off else "")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--noise-var", metavar="V[,V...]", default=None,
                       help="per-joint torque-noise variances in N^2 m^2: one value for every joint or one per "
                            f"joint, comma separated, or {words} [{default_help}]")
    group.add_argument("--noise-std", metavar="S[,S...]", default=None,
                       help="the same as standard deviations in N m (S^2 = V)")
    for name in old:
        if name in ("--sigma", "--sigma2"):
            group.add_argument(name, dest="noise_var", nargs="+", action=_Deprecated, new="--noise-var",
                               convert=_comma_join)
        elif name == "--noise":
            group.add_argument(name, dest="noise_std", action=_Deprecated, new="--noise-std")
        else:  # pragma: no cover - a programming error in a command module
            raise ValueError(f"unknown old noise spelling {name!r}")
    return group


def parse_noise_level(text: str, n_dof: int, *, option: str = "--noise-var", std: bool = False,
                      allow_off: bool = False, robot: str | None = None) -> tuple[float, ...]:
    """The per-joint torque-noise VARIANCES (N^2 m^2) that ``text`` gives for ``n_dof`` joints.

    ``text`` is one number (every joint), ``n_dof`` comma-separated numbers, ``paper``
    (:data:`~dynid_env.paper_setup.SIGMA2`, a 2-joint arm) or, with ``allow_off``, ``off``
    (zeros).  With ``std`` the numbers are standard deviations (N m) and are squared.  Values
    must be finite and > 0 (>= 0 with ``allow_off``).  The :class:`InputError` names ``option``,
    what was expected and what came.
    """
    unit = "standard deviations (N m)" if std else "variances (N^2 m^2)"
    who = f"{robot}'s {n_dof} joints" if robot else f"the robot's {n_dof} joints"
    word = str(text).strip().lower()
    if allow_off and word in ("off", "none"):
        return (0.0,) * n_dof
    if word == "paper":
        if n_dof != len(paper_setup.SIGMA2):
            raise InputError(f"{option} paper is the paper's {len(paper_setup.SIGMA2)} per-joint variances "
                             f"{paper_setup.SIGMA2} for its 2-joint arm, but {who}: give 1 or {n_dof} values")
        return tuple(float(v) for v in paper_setup.SIGMA2)
    words = "'paper'" + (" or 'off'" if allow_off else "")
    try:
        values = [float(v) for v in str(text).split(",")]
    except ValueError:
        raise InputError(f"{option}: expected per-joint {unit} as one number or comma-separated numbers, "
                         f"or {words}, got {text!r}") from None
    if len(values) == 1:
        values = values * n_dof
    if len(values) != n_dof:
        raise InputError(f"{option}: expected 1 or {n_dof} comma-separated {unit} for {who}, "
                         f"got {len(values)} ({text!r})")
    for j, v in enumerate(values):
        if not math.isfinite(v) or v < 0 or (v == 0 and not allow_off):
            bound = ">= 0" if allow_off else "> 0"
            raise InputError(f"{option}: expected finite {unit} {bound}, got {v!r} for joint {j + 1} ({text!r})")
    return tuple(v * v for v in values) if std else tuple(values)


def noise_variances(args, n_dof: int, *, allow_off: bool = False, robot: str | None = None):
    """The variances ``--noise-var`` or ``--noise-std`` give (see :func:`parse_noise_level`), or
    ``None`` when neither was given."""
    if getattr(args, "noise_std", None) is not None:
        return parse_noise_level(args.noise_std, n_dof, option="--noise-std", std=True, allow_off=allow_off,
                                 robot=robot)
    if getattr(args, "noise_var", None) is not None:
        return parse_noise_level(args.noise_var, n_dof, option="--noise-var", allow_off=allow_off, robot=robot)
    return None


def limit_overrides(args) -> dict | None:
    """The ``limits`` mapping for :func:`~dynid_env.model.robots.load_robot` that ``--limit`` gives:
    ``--limit velocity:j3=unlimited --limit acceleration=4.5`` ->
    ``{"velocity": {"j3": "unlimited"}, "acceleration": 4.5}``; None if no ``--limit``."""
    items = getattr(args, "limit", None)
    if not items:
        return None
    out: dict = {}
    for item in items:
        key, eq, value = item.partition("=")
        kind, colon, joint = key.strip().partition(":")
        kind, joint, value = kind.strip(), joint.strip(), value.strip()
        if not eq or not kind or not value or (colon and not joint):
            raise InputError(f"--limit: expected KIND[:JOINT]=VALUE (e.g. velocity:j3=unlimited or acceleration=4.5), "
                             f"got {item!r}")
        if value.lower() != "unlimited":
            try:
                value = float(value)
            except ValueError:
                raise InputError(f"--limit {item!r}: expected a number or 'unlimited', got {value!r}") from None
        else:
            value = "unlimited"
        if joint:
            per_joint = out.setdefault(kind, {})
            if not isinstance(per_joint, dict):
                raise InputError(f"--limit {item!r}: {kind} is already given for every joint")
            per_joint[joint] = value
        else:
            if kind in out:
                raise InputError(f"--limit {item!r}: {kind} is given twice")
            out[kind] = value
    return out


def model_of_result(args, result, result_path):
    """The model a result JSON identified, rebuilt as it was (robot, kind, tip link, what lies beyond
    it, payload, friction terms), with ``-r/--robot``, ``--tip-link``, ``--beyond-tip``, ``--payload``
    and ``--limit`` from the command line taking precedence; the parameters must match the result's."""
    from dynid_env.identification.identify import DEFAULT_FRICTION, resolve_model

    spec = result.model or {}
    if "robot" not in spec:
        raise InputError(f"{result_path} does not say which model it identified (no 'model' entry)")
    recorded = spec if not args.robot else None
    end = robot_options(args, recorded)
    model = resolve_model(args.robot or spec["robot"], spec.get("kind", "paper"), tip_link=end["tip_link"],
                          friction=spec.get("friction", DEFAULT_FRICTION),
                          limits=limit_overrides(args) if hasattr(args, "limit") else None,
                          beyond_tip=end["beyond_tip"], payload=end["payload"])
    if list(model.param_names) != list(result.param_names):
        where = f"-r/--robot {args.robot!r}" if args.robot else "the model"
        raise InputError(f"the result's parameters {result.param_names} do not match those of {where}: "
                         f"{model.param_names}")
    return model
