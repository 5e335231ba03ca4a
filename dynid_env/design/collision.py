"""Minimum distances between parts of the arm (self-collision by spheres), a workspace constraint.

A part is a sphere fixed to a link (centre in the link's frame, radius) or a link frame's origin
(a sphere of radius 0).  For each chosen pair ``(a, b)`` with minimum distance ``d``:

.. math:: \\lVert c_a(q) - c_b(q) \\rVert - r_a - r_b - d \\ge 0,
          \\qquad c(q) = p_i(q) + R_i(q)\\, c^{\\mathrm{link}}

with ``R_i, p_i`` the pose of the sphere's link frame (the URDF frame PyBullet reports,
:func:`~dynid_env.model.kinematics.link_frames`).  The distance is ``sqrt`` of a sum of squares,
so a complex step through it gives exact Jacobians; :class:`~dynid_env.design.workspace.ClearanceRows`
does the rest (rows at local minima on the fine grid, between-samples allowance, certification).

Link names: ``"base"`` (the base frame), every link of the chain and the tip link
(:func:`~dynid_env.model.kinematics.frame_names`).  ``dynid design --spheres FILE.toml`` reads
spheres and pairs from a file (:func:`read_spheres`), ``--min-distance A:B:METRES`` adds pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynid_env.errors import InputError
from dynid_env.model.kinematics import BASE_FRAME, chain_of, frame_names, link_frames
from dynid_env.plugins.workspace import WorkspaceConstraint, check_number

__all__ = ["Sphere", "MinDistance", "read_spheres"]


@dataclass(frozen=True)
class Sphere:
    """A sphere on ``link``: ``centre`` (3,) in the link's frame (m) and ``radius`` (m)."""

    name: str
    link: str
    centre: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.0

    @classmethod
    def of(cls, item, where: str = "a sphere") -> "Sphere":
        """From a Sphere, a mapping ``{name, link, centre, radius}`` or a tuple in that order."""
        if isinstance(item, Sphere):
            s = item
        elif isinstance(item, dict):
            unknown = set(item) - {"name", "link", "centre", "center", "radius"}
            if unknown or "name" not in item or "link" not in item:
                raise InputError(f"expected {where} with keys name, link, centre, radius (name and link required), "
                                 f"got keys {sorted(item)}")
            s = cls(item["name"], item["link"], item.get("centre", item.get("center", (0.0, 0.0, 0.0))),
                    item.get("radius", 0.0))
        elif isinstance(item, (tuple, list)) and 2 <= len(item) <= 4:
            s = cls(*item)
        else:
            raise InputError(f"expected {where} as Sphere(name, link, centre, radius) or a mapping, got {item!r}")
        if not isinstance(s.name, str) or not s.name or not isinstance(s.link, str) or not s.link:
            raise InputError(f"expected {where}'s name and link as non-empty strings, got {s.name!r}, {s.link!r}")
        try:
            centre = tuple(float(v) for v in s.centre)
        except (TypeError, ValueError):
            centre = ()
        if len(centre) != 3 or not np.all(np.isfinite(centre)):
            raise InputError(f"expected the centre of sphere {s.name!r} as 3 finite numbers (m, in the frame of "
                             f"{s.link!r}), got {s.centre!r}")
        radius = check_number(s.radius, f"the radius of sphere {s.name!r} (m)", minimum=0.0)
        return cls(s.name, s.link, centre, radius)

    def to_dict(self) -> dict:
        return {"name": self.name, "link": self.link, "centre": list(self.centre), "radius": self.radius}


class MinDistance(WorkspaceConstraint):
    """Pairs of spheres (or link origins) at least a distance apart: ``|c_a - c_b| - r_a - r_b >= d``."""

    name = "min_distance"
    aliases = ("self_collision",)
    summary = "surface distance of chosen sphere or link-origin pairs >= d (self-collision by spheres)"
    defaults = {"spheres": (), "pairs": ()}

    def _validate(self) -> None:
        spheres = [Sphere.of(s, f"sphere {i + 1}") for i, s in enumerate(self.spheres or ())]
        names = [s.name for s in spheres]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise InputError(f"expected unique sphere names, got {', '.join(map(repr, twice))} more than once")
        pairs = []
        for i, pair in enumerate(self.pairs or ()):
            if isinstance(pair, dict):
                pair = (pair.get("a"), pair.get("b"), pair.get("distance", 0.0))
            if not isinstance(pair, (tuple, list)) or len(pair) not in (2, 3) or not all(
                    isinstance(x, str) and x for x in pair[:2]):
                raise InputError(f"expected pair {i + 1} as (a, b, distance) with a and b sphere or link names, "
                                 f"got {pair!r}")
            a, b = pair[0], pair[1]
            if a == b:
                raise InputError(f"expected pair {i + 1} to name two different parts, got {a!r} twice")
            d = check_number(pair[2] if len(pair) == 3 else 0.0, f"the minimum distance of pair {a}:{b} (m)",
                             minimum=0.0)
            pairs.append((a, b, d))
        if not pairs:
            raise InputError("expected at least one pair for min_distance (pairs=[(a, b, metres)], or "
                             "--min-distance A:B:METRES / [[pair]] entries in the --spheres file), got none")
        self.spheres, self.pairs = tuple(spheres), tuple(pairs)
        self.options.update(spheres=[s.to_dict() for s in spheres], pairs=[list(p) for p in pairs])

    def bind(self, model) -> None:
        self.model = model
        chain = chain_of(model)
        links = [j.link_name for j in chain.joints]
        known = frame_names(model)
        by_name = {s.name: s for s in self.spheres}
        for s in self.spheres:
            if s.link not in known:
                raise InputError(f"expected the link of sphere {s.name!r} to be one of the chain's links "
                                 f"({', '.join(known)}), got {s.link!r}")
        last = chain.joints[-1]
        tip_R = np.eye(3) if last.tip_R is None else np.asarray(last.tip_R, dtype=float)
        tip_p = np.zeros(3) if last.tip_p is None else np.asarray(last.tip_p, dtype=float)

        def part(name, where):
            s = by_name.get(name) or (Sphere(name, name) if name in known else None)
            if s is None:
                raise InputError(f"expected {where} to be a sphere ({', '.join(by_name) or 'none defined'}) or a "
                                 f"link ({', '.join(known)}), got {name!r}")
            c = np.asarray(s.centre, dtype=float)
            if s.link == BASE_FRAME:
                return -1, c, s
            if s.link in links:
                return links.index(s.link), c, s
            return len(links) - 1, tip_p + tip_R @ c, s       # the tip link, beyond fixed joints
        self._parts = [(part(a, f"part a of pair {a}:{b}"), part(b, f"part b of pair {a}:{b}"), d)
                       for a, b, d in self.pairs]

    @staticmethod
    def _tag(s: Sphere) -> str:
        return repr(s.link) if s.name == s.link and s.radius == 0.0 and not any(s.centre) else \
            f"{s.name!r} on {s.link!r}"

    @property
    def labels(self) -> list[str]:
        return [f"the pair {self._tag(pa[2])}-{self._tag(pb[2])}" for pa, pb, _ in self._parts]

    def centres(self, q):
        """Centres of every pair's parts in the base frame: two arrays (M, n_pairs, 3); complex-safe."""
        R, p = link_frames(self.model, q)
        out = []
        for side in (0, 1):
            cols = []
            for pair in self._parts:
                i, c, _ = pair[side]
                cols.append(np.broadcast_to(c, (R.shape[0], 3)).astype(R.dtype) if i < 0 else p[:, i] + R[:, i] @ c)
            out.append(np.stack(cols, axis=1))
        return out

    def clearance(self, q):
        ca, cb = self.centres(q)
        d = ca - cb
        dist = np.sqrt(np.sum(d * d, axis=-1))            # not abs/norm: a complex step passes through
        r = np.array([pa[2].radius + pb[2].radius + dmin for pa, pb, dmin in self._parts])
        return dist - r

    def home_message(self, k: int, value: float) -> str:
        pa, pb, dmin = self._parts[k]
        gap = value + dmin
        return (f"{self.labels[k]} at the home posture is {gap:.4g} m apart (surface distance), less than its "
                f"minimum {dmin:g} m by {-value:.4g} m; choose another home posture, smaller spheres or a "
                f"smaller distance")


def read_spheres(path) -> dict:
    """Spheres and pairs from a TOML file, as options of :class:`MinDistance` (``spheres``, ``pairs``).

    ``[[sphere]]`` tables with ``name``, ``link``, ``centre = [x, y, z]`` (m, link frame) and
    ``radius`` (m); ``[[pair]]`` tables with ``a``, ``b`` (sphere or link names) and ``distance`` (m).
    """
    import tomllib
    from pathlib import Path

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"expected --spheres to be a readable TOML file, got {str(path)!r} ({exc.strerror})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"expected --spheres {str(path)!r} to be valid TOML, got: {exc}") from exc
    unknown = sorted(set(data) - {"sphere", "pair"})
    if unknown:
        raise InputError(f"expected only [[sphere]] and [[pair]] tables in {str(path)!r}, got {', '.join(unknown)}")
    spheres = [Sphere.of(s, f"[[sphere]] {i + 1} of {path.name}").to_dict() for i, s in enumerate(data.get("sphere", []))]
    pairs = []
    for i, pair in enumerate(data.get("pair", [])):
        if not isinstance(pair, dict) or set(pair) - {"a", "b", "distance"} or not {"a", "b"} <= set(pair):
            raise InputError(f"expected [[pair]] {i + 1} of {path.name} with keys a, b and distance, got "
                             f"{sorted(pair) if isinstance(pair, dict) else pair!r}")
        pairs.append((pair["a"], pair["b"], pair.get("distance", 0.0)))
    return {"spheres": spheres, "pairs": pairs}
