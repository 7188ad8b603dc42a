"""The ``therblig`` command line.

    therblig run SCENARIO [options]     run a scenario in simulation (``therblig run --help``)
    therblig bench NAME [options]       run a benchmark (``therblig bench --help``)
    therblig demo SCENARIO [options]    show a task, then let the robot do it
    therblig program --from-demo FILE   a saved demonstration to a program, without running it

Errors a user can fix are printed as one line ``therblig: error: …`` with exit code 2;
an unexpected failure prints one line too (exit code 70) and ``--debug`` shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from typing import Sequence

EXIT_USAGE = 2
EXIT_INTERNAL = 70


_LAZY: dict[tuple[str, ...], tuple[argparse.ArgumentParser, str]] = {}


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line and exit with code 2."""

    def error(self, message: str) -> None:  # pragma: no cover - exercised through main()
        self.exit(EXIT_USAGE, f"therblig: error: {message} (see {self.prog} --help)\n")


def _registry_group(sub, name: str, help_text: str, registry: dict[str, tuple[str, str]],
                    metavar: str) -> None:
    parser = sub.add_parser(name, help=help_text, description=f"{help_text}; `therblig {name} {metavar} --help` "
                            f"explains each.")
    inner = parser.add_subparsers(dest="target", metavar=metavar, parser_class=_Parser)
    inner.required = True
    for key, (module, summary) in registry.items():
        child = inner.add_parser(key, help=summary, description=summary,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
        child.set_defaults(_module=module)
        _LAZY[(name, key)] = (child, module)


def build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    """Build the parser; only the module of the chosen command is imported."""
    from therblig.registry import BENCHMARKS, COMMANDS, DEMOS, SCENARIOS

    parser = _Parser(
        prog="therblig",
        description="Program robots by showing them: gestures and demonstrations become "
        "therbligs, behaviour trees and jerk-limited motion on simulated robots.",
        epilog="Examples:\n"
        "  therblig demo cube-stacking --order red,blue,green --seed 4 --out artefacts/demo\n"
        "      (show the task by hand in front of the camera; the UR3 repeats it)\n"
        "  therblig program --from-demo artefacts/demo/demonstration.npz --xml program.xml\n"
        "  therblig run cube-stacking --order green,red,blue --seed 3\n"
        "  therblig run teleop --user 2 --seed 5 --json\n"
        "  therblig bench motion --json\n"
        "Each command explains itself: therblig COMMAND --help, therblig run SCENARIO --help.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of unexpected errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    _registry_group(sub, "run", "run a scenario in simulation", SCENARIOS, "SCENARIO")
    _registry_group(sub, "bench", "run a benchmark", BENCHMARKS, "NAME")
    if DEMOS:
        _registry_group(sub, "demo", "show a task, then let the robot do it", DEMOS, "SCENARIO")
    for key, (module, summary) in COMMANDS.items():
        command = sub.add_parser(key, help=summary, formatter_class=argparse.RawDescriptionHelpFormatter)
        _LAZY[(key,)] = (command, module)

    # Import the module of the chosen command and let it add its own options.
    words = [a for a in argv if not a.startswith("-")]
    key = (words[0], words[1]) if len(words) >= 2 and (words[0], words[1]) in _LAZY else tuple(words[:1])
    if key in _LAZY:
        child, module = _LAZY[key]
        mod = importlib.import_module(module)
        if mod.__doc__:
            child.description = mod.__doc__.strip()
        mod.add_arguments(child)
        child.set_defaults(_main=mod.main)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    from common.errors import TherbligError

    # Only errors that say what the user should change; anything else is a bug (exit 70).
    return (TherbligError, OSError)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        handler = getattr(args, "_main", None)
        if handler is None:
            parser.print_help()
            return EXIT_USAGE
        return int(handler(args) or 0)
    except SystemExit as exc:
        return int(exc.code or 0) if isinstance(exc.code, int) else EXIT_USAGE
    except BrokenPipeError:  # the reader went away (``| head``): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("therblig: interrupted", file=sys.stderr)
        return 130
    except _user_errors() as exc:
        if debug:
            traceback.print_exc()
        print(f"therblig: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - the last line of defence: no traceback for users
        if debug:
            traceback.print_exc()
        else:
            print(f"therblig: internal error ({type(exc).__name__}): {exc} "
                  "(rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
