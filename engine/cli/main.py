"""Entry point of the ``penwalk`` console script.

>>> from penwalk.cli.main import main
>>> main(["--version"])  # doctest: +SKIP
penwalk 0.1.0

Each verb is a module ``penwalk.cli.<name>`` with ``add_arguments(parser)`` and ``run(args) -> int``
(its docstring is the verb's help), imported lazily so ``penwalk decode`` never loads pyglet.
Errors are one line and a ``hint:`` (docs/outputs.md); signals and exit statuses: docs/cli.md,
"Verbs and options".
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import gc
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from .. import __version__
from ..errors import OutputError, PenwalkError
from ._signals import Interrupted, exit_status, signals_interrupt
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


class _Parser(argparse.ArgumentParser):
    """argparse's parser, its errors in penwalk's form: one ``penwalk: error:`` line and a ``hint:``.

    argparse would print the whole usage block and its own ``PROG: error:`` line; a mistyped
    value is a bad input like any other (docs/outputs.md, "Errors").  The subparsers are of this
    class too (``add_subparsers`` makes its parsers of the parent's class).
    """

    def _print_message(self, message: str, file: Any = None) -> None:
        # argparse's own drops an OSError: `penwalk --help >&-` would exit 0 having written nothing.
        if message:
            (file or sys.stderr).write(message)

    def error(self, message: str) -> NoReturn:
        verb = self.prog.removeprefix("penwalk").strip()
        print(f"penwalk: error: {verb + ': ' if verb else ''}{message}", file=sys.stderr)
        print(f"hint: `penwalk {verb + ' ' if verb else ''}--help` lists the options (docs/cli.md)", file=sys.stderr)
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available verb."""
    parser = _Parser(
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


class _ClosedStream:
    """Stands for a standard stream that was closed when penwalk started: writing to it fails."""

    closed = False

    def write(self, text: str) -> int:
        raise OSError(errno.EBADF, "the stream was closed when penwalk started")

    def flush(self) -> None:
        """Nothing is buffered."""

    def isatty(self) -> bool:
        return False

    def fileno(self) -> int:
        raise OSError(errno.EBADF, "the stream was closed when penwalk started")


def _guard_standard_streams() -> None:
    """A closed fd 0/1/2 gets /dev/null, so no file penwalk opens lands on it.

    Otherwise a tablet or a take opened as fd 1 would receive whatever is printed.  A
    closed stdout then still fails (``_ClosedStream``): data is never dropped silently;
    a closed stderr takes the messages to /dev/null.
    """
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
            if fd == 1:
                sys.stdout = _ClosedStream()  # type: ignore[assignment]
            elif fd == 2:
                sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - the process's stderr from now on
    if sys.stdout is None:
        sys.stdout = _ClosedStream()  # type: ignore[assignment]
    if sys.stderr is None:
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115


def _stdout_error(exc: OSError) -> OutputError:
    """The error for a failed write to stdout; later writes at exit go to /dev/null."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())  # the interpreter's final flush must not fail again
        os.close(null)
    return OutputError(f"cannot write to stdout: {exc.strerror or exc}",
                       hint="write to a file or a pipe that can take it (`> out.txt`)")


def _help_not_written(exc: OSError) -> int:
    """``--help`` or ``--version`` could not reach stdout: as a verb's output (a reader gone is no error)."""
    if isinstance(exc, BrokenPipeError):
        sys.stderr.close()
        return 0
    return _report(_stdout_error(exc))


def _report(exc: PenwalkError, verb: str | None = None) -> int:
    print(f"penwalk: error: {exc}", file=sys.stderr)
    # Every error comes with a hint; one raised without its own points to the verb's options.
    hint = exc.hint or f"see `penwalk {verb or ''} --help`".replace("  ", " ")
    print(f"hint: {hint}", file=sys.stderr)
    return exc.exit_status


def command() -> int:
    """The ``penwalk`` console script and ``python -m penwalk``: ``main``, then the process ends.

    What is left when ``main`` returns (imported modules, the caches a take filled) is frozen
    (``gc.freeze``), so the interpreter's last collection at exit does not walk all of it: a
    long take's was about 0.1 s of the command's time.  Only here, not in ``main``: a caller
    that goes on (the tests, a script calling ``main``) keeps its collector as it was.
    """
    status = main()
    gc.freeze()
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``penwalk`` command line; returns the exit status."""
    _guard_standard_streams()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit:  # --help, --version (or a refusal): what they printed must reach stdout
        try:
            sys.stdout.flush()
        except OSError as exc:
            return _help_not_written(exc)
        raise
    except OSError as exc:  # their write to stdout failed (a closed stdout)
        return _help_not_written(exc)
    if not getattr(args, "_run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        with signals_interrupt():
            validate_args(args)  # every option and input file, before the verb starts
            status = int(args._run(args) or 0)
            sys.stdout.flush()  # a full stdout must fail here, not in the interpreter's exit
        return status
    except PenwalkError as exc:
        return _report(exc, args.verb)
    except KeyboardInterrupt as exc:
        # Take verbs end their take and write it themselves; anything else that is interrupted
        # has written no file (outputs are staged, penwalk.run.fileio).
        signum = exc.signum if isinstance(exc, Interrupted) else 2
        print("penwalk: interrupted; no files written", file=sys.stderr)
        return exit_status(signum)
    except BrokenPipeError:
        # `penwalk decode | head`: the reader went away; not an error.
        sys.stderr.close()
        return 0
    except OSError as exc:
        if exc.filename is None and exc.errno in _STDOUT_ERRNOS:
            return _report(_stdout_error(exc), args.verb)
        raise


# A write to stdout fails with these (closed, /dev/full, a full disk, a quota, a hung-up terminal).
_STDOUT_ERRNOS = {errno.EBADF, errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO}


if __name__ == "__main__":
    raise SystemExit(main())
