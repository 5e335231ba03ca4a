"""The ``dynid`` command line.

Each sub-command lives in its own module of this package and exposes
``register(subparsers)``, which adds an :mod:`argparse` parser whose
``func(args) -> int`` runs it.  Modules are discovered, so adding a command
touches no other file; modules whose name starts with ``_`` are helpers, not
commands (``_common``: the options every command shares, see docs/cli.md;
``_progress``: the progress display).  Library code never prints or exits; this boundary
catches :class:`~dynid_env.errors.DynIdError`, prints one line and exits 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from dynid_env.errors import DynIdError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from dynid_env import __version__

    parser = argparse.ArgumentParser(
        prog="dynid",
        description="Dynamic parameter identification of robot manipulators.",
    )
    parser.add_argument("--version", action="version", version=f"dynid-env {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    # a user of the command line wants the warning, not the library line that raised it
    return f"dynid: warning: {message} ({category.__name__})\n"


def main(argv: list[str] | None = None) -> int:
    import warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    previous = warnings.formatwarning
    warnings.formatwarning = _one_line_warning  # only how a shown warning is printed; filters are untouched
    try:
        return int(args.func(args) or 0)
    except DynIdError as exc:
        print(f"dynid {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `dynid plugins --json | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print(f"dynid {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.formatwarning = previous


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
