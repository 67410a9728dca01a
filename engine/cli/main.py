"""Entry point of the ``penwalk`` console script.

>>> from penwalk.cli.main import main
>>> main(["--version"])  # doctest: +SKIP
penwalk 0.1.0

Each verb is a module ``penwalk.cli.<name>`` with ``add_arguments(parser)`` and
``run(args) -> int`` (its docstring's first line is the verb's help).  Verbs are
imported lazily so ``penwalk decode`` never loads pyglet.  Data goes to stdout or
files, messages to stderr.  A ``PenwalkError`` becomes one line ``penwalk: error:
<reason>`` plus a ``hint:`` line and the error's exit status; Ctrl-C exits 0 after
the verb has finished its files.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import PenwalkError
from ._validate import validate_args

# Verb name -> module under penwalk.cli, in the order `penwalk --help` lists them.
VERBS = {
    "devices": "devices",
    "record": "record",
    "replay": "replay",
    "demo": "demo",
    "export": "export",
    "decode": "decode",
    "simulate": "simulate",
    "bench": "bench",
    "blender-addon": "blender_addon",
}


def _available_verbs() -> dict[str, str]:
    return {verb: mod for verb, mod in VERBS.items() if importlib.util.find_spec(f"{__package__}.{mod}") is not None}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available verb."""
    parser = argparse.ArgumentParser(
        prog="penwalk",
        description="Walk two pens over a dual-track Wacom Intuos tablet; get footprints and animation.",
    )
    parser.add_argument("--version", action="version", version=f"penwalk {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for verb, mod_name in _available_verbs().items():
        module = importlib.import_module(f"{__package__}.{mod_name}")
        doc = (module.__doc__ or "").strip().splitlines()
        help_line = doc[0] if doc else verb
        p = sub.add_parser(verb, help=help_line, description="\n".join(doc) or None,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``penwalk`` command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        validate_args(args)  # every option and input file, before the verb starts
        return int(args._run(args) or 0)
    except PenwalkError as exc:
        print(f"penwalk: error: {exc}", file=sys.stderr)
        if exc.hint:
            print(f"hint: {exc.hint}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        # Verbs finish their files in `finally` blocks; an interrupt is a normal stop.
        print("penwalk: interrupted; files written", file=sys.stderr)
        return 0
    except BrokenPipeError:
        # `penwalk decode | head`: the reader went away; not an error.
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
