"""The ``safewing`` command line: parse, call the library, exit code. Nothing imports this package.

Exit codes: 0 ok; 1 a run ended with a separation below d_safe; 2 bad input (one line on
stderr, never a traceback); 3 an internal error (one line, and where the traceback was written;
``--debug`` prints it); 130 interrupted (Ctrl-C); 143 terminated (SIGTERM, stopped as cleanly).

Each command group is one module with ``register(subparsers)`` next to its ``cmd_*``
functions; :data:`GROUPS` is the table that builds the parser, in the order of ``--help``. The
groups (and with them numpy and the library) are imported by :func:`main` inside its error
policy, so a Ctrl-C while the program starts ends as cleanly (one line, exit 130) as later.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import traceback
from types import FrameType

from .._version import __version__
from ..errors import SafewingError
from ._common import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_UNSAFE,
    Parser,
    UsageError,
    configure_logging,
)

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_TERMINATED",
    "EXIT_UNSAFE",
    "GROUPS",
    "build_parser",
    "main",
]

#: The command groups (modules of this package), in the order their subcommands appear in
#: ``safewing --help``.
GROUPS = ("runs", "experiments", "campaign", "replay", "compare")


class _Terminated(KeyboardInterrupt):
    """SIGTERM, turned into the interruption that Ctrl-C raises, so that it stops as cleanly."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise _Terminated


def build_parser() -> argparse.ArgumentParser:
    """The ``safewing`` parser: ``--debug`` and the subcommands of every group in :data:`GROUPS`."""
    parser = Parser(
        prog="safewing",
        description="Collision avoidance for fixed-wing UAV fleets with limited range sensing "
        "(control barrier functions, Squires et al. ICRA 2021).",
    )
    parser.add_argument("--debug", action="store_true", help="print the traceback of an internal error")
    parser.add_argument("--version", action="version", version=f"safewing {__version__}")
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument("-q", "--quiet", dest="log_quiet", action="store_true",
                      help="warnings and errors only: no notices, no progress display")  # fmt: skip
    talk.add_argument("-v", "--verbose", dest="log_verbose", action="store_true",
                      help="debug messages too, and progress lines when stderr is not a terminal")  # fmt: skip
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name in GROUPS:
        importlib.import_module(f".{name}", __name__).register(subparsers)
    return parser


def _first_line(exc: BaseException) -> str:
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code.

    SIGTERM (a job scheduler's stop, ``kill``) stops the command as Ctrl-C does: whatever was
    complete stays (a campaign's ledger keeps its finished tasks, a run folder is replaced only
    when complete), the workers of a process pool are stopped, exit code 143.
    """
    import signal
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _main(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str] | None) -> int:
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
        configure_logging(-1 if args.log_quiet else 1 if args.log_verbose else 0)
        return args.func(args)
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SafewingError, OSError) as exc:
        print(f"safewing: error: {_first_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        how = "terminated" if isinstance(exc, _Terminated) else "interrupted"
        print(f"safewing: {how}; nothing was written over (outputs are replaced only when complete)",
              file=sys.stderr)  # fmt: skip
        return EXIT_TERMINATED if isinstance(exc, _Terminated) else EXIT_INTERRUPTED
    except Exception as exc:
        if debug:
            traceback.print_exc()
        else:
            handle, path = tempfile.mkstemp(prefix="safewing-traceback-", suffix=".txt")
            with os.fdopen(handle, "w") as log:
                traceback.print_exc(file=log)
            print(
                f"safewing: internal error: {type(exc).__name__}: {_first_line(exc)} (traceback in {path}; "
                f"--debug prints it)",
                file=sys.stderr,
            )
        return EXIT_INTERNAL
