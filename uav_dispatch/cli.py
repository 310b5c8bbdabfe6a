"""The ``uav-dispatch`` command line: one subcommand per module, listed in one table.

Each subcommand module defines ``DESCRIPTION`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``; it is imported only when its subcommand runs, so ``uav-dispatch --help``
stays fast. Bad input ends with one line on stderr and a non-zero exit code, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import Any

import uav_dispatch
from uav_dispatch.tools.context import running_command
from uav_dispatch.tools.signals import Interrupted, handle_signals, interruption

#: Subcommand name -> (module, one-line help).
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": (
        "uav_dispatch.tools.demo",
        "plan on a field, print the dispatch decision, save a PNG",
    ),
    "bench": (
        "uav_dispatch.tools.benchmarks.command",
        "time the planner (planner table, paper scenarios 2-4) and the environments",
    ),
    "evaluate": (
        "uav_dispatch.tools.evaluation.evaluate",
        "run dispatch policies on the same seeded episodes and compare",
    ),
    "evaluate-fleet": (
        "uav_dispatch.tools.evaluation.fleet",
        "run flight policies on the same seeded fleet-env episodes and compare",
    ),
    "dataset": (
        "uav_dispatch.tools.dataset",
        "record a policy's episodes as a Minari dataset (imitation / offline RL data)",
    ),
    "train": (
        "uav_dispatch.tools.training.command",
        "train a stable-baselines3 policy from a YAML config",
    ),
    "bc": (
        "uav_dispatch.tools.training.bc",
        "train a dispatcher by behaviour cloning on a Minari dataset (uav-dispatch dataset)",
    ),
    "report": (
        "uav_dispatch.tools.training.results",
        "evaluate finished training runs against the baselines: tables and plots",
    ),
    "render": (
        "uav_dispatch.tools.render_episode",
        "record one episode of either env under a policy as a GIF or MP4",
    ),
}

#: Exceptions that mean "bad input": reported in one line, exit code 2. ``OSError`` covers a
#: path that is missing, a folder, under a file (``NotADirectoryError``) or not permitted.
#: ``MemoryError`` is a last resort: sizes are checked against the machine's memory before
#: they are allocated (``uav_dispatch/world/memory.py``), but an estimate can fall short.
USER_ERRORS = (ValueError, TypeError, KeyError, OSError, MemoryError)


class CliError(Exception):
    """A problem to report to the user in one line."""


#: The range of every integer option: a 64-bit integer (a count or a seed beyond it means
#: nothing here; commands bound their counts further, e.g. ``--episodes``).
INT_LIMIT = 2**63 - 1


def _int(text: str) -> int:
    """``int`` for argparse, refusing integers outside 64 bits in one line (a 400-digit
    ``--seed`` would otherwise fail deep inside as an OverflowError)."""
    value = int(text)
    if abs(value) > INT_LIMIT:
        digits = len(text.strip().lstrip("+-"))
        raise argparse.ArgumentTypeError(
            f"{digits}-digit integer, outside the 64-bit range (|value| <= {INT_LIMIT})"
        )
    return value


_int.__name__ = "int"  # argparse names the type in its "invalid int value" message


class _OneLineParser(argparse.ArgumentParser):
    """argparse prints usage plus a message on bad arguments; we print one line. Integer
    options are bounded to 64 bits (:data:`INT_LIMIT`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # argparse looks the type up in this registry, so ``type=int`` gets the bound.
        self.register("type", int, _int)

    def error(self, message: str) -> None:  # type: ignore[override]
        raise CliError(f"{self.prog}: {message}")


def build_parser(commands: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser; only the subcommands in ``commands`` are imported (default all)."""
    parser = _OneLineParser(
        prog="uav-dispatch", description="Multi-UAV dispatch environments and oracle planner."
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    for name in commands if commands is not None else COMMANDS:
        module_name, help_text = COMMANDS[name]
        command = sub.add_parser(name, help=help_text, description=help_text)
        _load(module_name).add_arguments(command)
    return parser


def _load(module_name: str):
    return importlib.import_module(module_name)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    # Import only the subcommand that runs (numba kernels and torch load slowly).
    chosen = next((a for a in args_list if a in COMMANDS), None)
    # SIGTERM ends a command like Ctrl-C: cleanup runs, the exit code says which one.
    with handle_signals():
        return _main(args_list, chosen)


def _main(args_list: list[str], chosen: str | None) -> int:
    try:
        parser = build_parser([chosen] if chosen else None)
        args = parser.parse_args(args_list)
        if args.version:
            print(uav_dispatch.__version__)
            return 0
        if args.command is None:
            parser.print_help()
            return 2
        # Folders a command writes carry its name (uav_dispatch.tools.io: it replaces only
        # its own).
        with running_command(args.command):
            return int(_load(COMMANDS[args.command][0]).run(args) or 0)
    except CliError as error:
        print(str(error), file=sys.stderr)
        return 2
    except USER_ERRORS as error:
        print(f"uav-dispatch: error: {error_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as error:
        return _interrupted(error)
    except Exception as error:
        # A signal that arrived inside a compiled kernel's callback comes wrapped.
        stop = interruption(error)
        if stop is None:
            raise
        return _interrupted(stop)


def _interrupted(error: KeyboardInterrupt) -> int:
    """Report an interruption in one line; its exit code."""
    stop = error if isinstance(error, Interrupted) else Interrupted()
    hint = f": {stop.hint}" if stop.hint else ""
    print(f"uav-dispatch: interrupted ({stop.name}){hint}", file=sys.stderr)
    return stop.exit_code


def error_line(error: BaseException) -> str:
    """The one-line message of a user error: an ``OSError`` names its path, a ``KeyError``
    loses its quotes, line breaks become spaces."""
    if isinstance(error, KeyError) and error.args:
        text = str(error.args[0])
    elif isinstance(error, OSError) and error.filename is not None and error.strerror:
        other = f" -> {error.filename2}" if error.filename2 is not None else ""
        text = f"{error.filename}{other}: {error.strerror}"
    elif isinstance(error, MemoryError):
        text = f"out of memory ({error or 'no details'}): use smaller sizes"
    else:
        text = str(error) or type(error).__name__
    return " ".join(text.split())


def run_or_exit(argv: Sequence[str]) -> None:
    """Run one command for a script (``baselines/``): echo it, and end the process with its
    exit code when it fails."""
    print("$ uav-dispatch " + " ".join(argv), flush=True)
    code = main(argv)
    if code:
        sys.exit(code)


if __name__ == "__main__":
    sys.exit(main())
