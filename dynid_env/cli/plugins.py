"""``dynid plugins``: list criteria, estimators and backends and who provides them.

Like pytest's header, each entry shows the distribution and version that
provides it; plugins that failed to load are listed with their error, and
third-party ones skipped by ``DYNID_DISABLE_PLUGIN_AUTOLOAD`` are shown too.
Exit status: 0, or 1 with ``--strict`` when any plugin failed.
"""

from __future__ import annotations

import argparse
import json

import dynid_env.plugins as plugin_host
from dynid_env.plugins.registry import DISABLE_AUTOLOAD_ENV, KINDS, PluginFailure, PluginHost, PluginInfo

__all__ = ["register", "run", "collect", "format_text"]


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "plugins",
        help="list criteria, estimators and backends with their providers",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.add_argument("--strict", action="store_true", help="exit with status 1 if any plugin failed")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="show the full traceback of each failed plugin")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # Looked up at call time so that tests (and embedding apps) can swap the host.
    host = plugin_host.get_host()
    report = collect(host)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(format_text(report, host.failures if args.verbose else None))
    return 1 if args.strict and report["failures"] else 0


def collect(host: PluginHost) -> dict:
    """Everything ``dynid plugins`` shows, as JSON-ready data."""
    from dynid_env import __version__

    report: dict = {
        "dynid_env": __version__,
        "group": plugin_host.ENTRY_POINT_GROUP,
        "autoload": host.autoload,
    }
    report["alias_clashes"] = []
    for attr in KINDS:
        registry = host.registry(attr)
        report[attr] = [_info_json(i) for i in registry.infos()]
        report["alias_clashes"] += [{"kind": attr, "alias": alias, "claimed_by": [i.name for i in infos]}
                                    for alias, infos in registry.alias_clashes.items()]
    report["distributions"] = [{"name": d, "version": v} for d, v in host.distributions()]
    report["failures"] = [_failure_json(f) for f in host.failures]
    report["skipped"] = [{"plugin": s.name, "dist": s.dist, "version": s.version, "value": s.value,
                          "reason": s.reason} for s in host.skipped]
    return report


def _info_json(info: PluginInfo) -> dict:
    return {"name": info.name, "aliases": list(info.aliases), "summary": info.summary,
            "class": f"{info.module}.{info.obj.__qualname__}", "module": info.module,
            "dist": info.dist, "version": info.version, "plugin": info.plugin, "builtin": info.builtin}


def _failure_json(failure: PluginFailure) -> dict:
    cause = failure.error.__cause__
    return {"plugin": failure.name, "dist": failure.dist, "version": failure.version,
            "kind": failure.kind, "error": str(failure.error),
            "error_type": type(failure.error).__name__,
            "cause": None if cause is None else f"{type(cause).__name__}: {cause}"}


def _provider(dist: str | None, version: str | None) -> str:
    if dist is None:
        return "(registered at run time)"
    return f"{dist} {version}" if version else dist


def format_text(report: dict, failures: list[PluginFailure] | None = None) -> str:
    """The human-readable listing; ``failures`` given -> their tracebacks appended."""
    autoload = "on" if report["autoload"] else f"off ({DISABLE_AUTOLOAD_ENV} is set)"
    dists = ", ".join(f"{d['name']}-{d['version']}" if d["version"] else d["name"]
                      for d in report["distributions"]) or "none"
    lines = [f"dynid-env {report['dynid_env']} -- entry-point group '{report['group']}', "
             f"third-party autoload {autoload}",
             f"plugins: {dists}"]
    for attr in KINDS:
        rows = report[attr]
        lines += ["", f"{attr} ({len(rows)}):"]
        if not rows:
            lines.append("  (none)")
            continue
        table = [(r["name"] + (f" ({', '.join(r['aliases'])})" if r.get("aliases") else ""),
                  _provider(r["dist"], r["version"]), r["class"]) for r in rows]
        widths = [max(len(row[c]) for row in table) for c in range(2)]
        for (name, provider, cls), r in zip(table, rows):
            lines.append(f"  {name.ljust(widths[0])}  {provider.ljust(widths[1])}  {cls}")
            if r.get("summary"):
                lines.append(f"  {''.ljust(widths[0])}  {r['summary']}")
    if report.get("alias_clashes"):
        lines += ["", f"alias clashes ({len(report['alias_clashes'])}), refused at lookup:"]
        lines += [f"  {c['kind']} alias {c['alias']!r} claimed by {', '.join(c['claimed_by'])}"
                  for c in report["alias_clashes"]]
    if report["failures"]:
        lines += ["", f"failed ({len(report['failures'])}):"]
        for f in report["failures"]:
            what = f" [{f['kind']}]" if f["kind"] else ""
            lines.append(f"  {f['plugin']} ({_provider(f['dist'], f['version'])}){what}: {f['error']}")
        if failures is None:
            lines.append("  (run `dynid plugins --verbose` for tracebacks)")
    if report["skipped"]:
        lines += ["", f"skipped ({len(report['skipped'])}), because {DISABLE_AUTOLOAD_ENV} is set:"]
        lines += [f"  {s['plugin']} ({_provider(s['dist'], s['version'])}) = {s['value']}"
                  for s in report["skipped"]]
    if failures:
        lines += ["", "tracebacks:"]
        for f in failures:
            lines += ["", f"--- {f.name}", f.format_traceback().rstrip()]
    return "\n".join(lines)
