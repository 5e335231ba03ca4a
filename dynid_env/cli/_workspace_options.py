"""``dynid design``'s workspace options beyond ``--floor``: distances between links and plugin constraints.

Grammar (docs/cli.md)::

    --min-distance A:B:METRES        repeatable; A, B: link names, 'base' or sphere names of --spheres
    --spheres FILE.toml              [[sphere]] name, link, centre = [x, y, z], radius; [[pair]] a, b, distance
    --constraint NAME[:KEY=VALUE,...]  repeatable; a registered workspace constraint (`dynid plugins`);
                                     VALUE: a number, none, true/false, x/y/z (a vector) or text

Each constraint is built and bound to the robot here, before the optimisation, so a bad link name
fails at once with the option's name and the list of links.
"""

from __future__ import annotations

__all__ = ["add_workspace_options", "workspace_constraints", "parse_constraint"]


def add_workspace_options(p) -> None:
    p.add_argument("--min-distance", action="append", default=[], metavar="A:B:METRES",
                   help="keep parts A and B (link names -- their frame origins --, 'base', or sphere names from "
                        "--spheres) at least METRES apart (sphere surfaces), repeatable, e.g. "
                        "lbr_iiwa_link_7:lbr_iiwa_link_1:0.1 [none]")
    p.add_argument("--spheres", metavar="FILE.toml", default=None,
                   help="spheres on links ([[sphere]] name, link, centre = [x, y, z] in the link frame, radius) "
                        "and pairs to keep apart ([[pair]] a, b, distance), in metres; see docs/design.md")
    p.add_argument("--constraint", action="append", default=[], metavar="NAME[:KEY=VALUE,...]",
                   help="a registered workspace constraint with its options, repeatable, e.g. floor:height=0.1 "
                        "or a plugin's (`dynid plugins` lists them); vectors as x/y/z")


def _value(text: str):
    low = text.strip().lower()
    if low == "none":
        return None
    if low in ("true", "false"):
        return low == "true"
    try:
        return float(text)
    except ValueError:
        pass
    if "/" in text:
        try:
            return tuple(float(v) for v in text.split("/"))
        except ValueError:
            pass
    return text.strip()


def parse_constraint(text: str):
    """``"floor:height=0.1"`` -> ``("floor", {"height": 0.1})``."""
    from dynid_env.errors import InputError

    name, _, rest = str(text).partition(":")
    if not name.strip():
        raise InputError(f"expected --constraint NAME[:KEY=VALUE,...], got {text!r}")
    options = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise InputError(f"expected --constraint {name}:KEY=VALUE,... with KEY=VALUE items, got {item!r} in {text!r}")
        options[key.strip()] = _value(value)
    return name.strip(), options


def _pair(text: str):
    from dynid_env.errors import InputError

    parts = str(text).split(":")
    if len(parts) != 3 or not parts[0] or not parts[1]:
        raise InputError(f"expected --min-distance A:B:METRES (two part names and a distance), got {text!r}")
    try:
        d = float(parts[2])
    except ValueError:
        raise InputError(f"expected the METRES of --min-distance {text!r} as a number, got {parts[2]!r}") from None
    return parts[0], parts[1], d


def workspace_constraints(args, robot, host=None) -> list:
    """The constraint instances of ``--floor``, ``--spheres``/``--min-distance`` and ``--constraint``, bound to
    ``robot`` (not to the parameter model, which for planar2's paper model has no chain)."""
    from dynid_env.errors import InputError, PluginError, UnknownOptionError

    out = []
    if args.floor is not None:
        from dynid_env.design.workspace import Floor

        out.append(Floor(height=args.floor))
        out[-1].bind(robot)
    if args.spheres or args.min_distance:
        from dynid_env.design.collision import MinDistance, read_spheres

        spec = read_spheres(args.spheres) if args.spheres else {"spheres": [], "pairs": []}
        pairs = spec["pairs"] + [_pair(t) for t in args.min_distance]
        try:
            c = MinDistance(spheres=spec["spheres"], pairs=pairs)
            c.bind(robot)
        except InputError as exc:
            raise InputError(f"--min-distance/--spheres: {exc}") from exc
        out.append(c)
    if args.constraint:
        from dynid_env.design.workspace import resolve_workspace

        for text in args.constraint:
            name, options = parse_constraint(text)
            try:
                c = resolve_workspace([(name, options)], host=host)[0]
                c.bind(robot)
            except (InputError, UnknownOptionError, PluginError) as exc:
                raise type(exc)(f"--constraint {text}: {exc}") from exc
            out.append(c)
    return out
