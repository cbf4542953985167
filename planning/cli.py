"""The ``harvest-arm`` command line.

Each topic module in :mod:`planning.commands` exposes ``register(subparsers)``, adding its
subcommands with ``set_defaults(run=function)``; ``run(args)`` returns the exit code.
Errors become one line on stderr: exit 2 for bad input (an :class:`arm.errors.InvalidInput`, or
an ``OSError`` on a path the user gave), 1 for other failures, never a traceback (``-v`` logs
the traceback of an unexpected error).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import sys

# One entry per topic module; each registers its own subcommands.
COMMAND_MODULES = [
    "planning.commands.kinematics",
    "planning.commands.bench",
    "planning.commands.pick",
    "planning.commands.demo",
    "planning.commands.vision",
    "planning.commands.ursim",
    "planning.commands.workspace",
    "planning.commands.trajectory",
    "planning.commands.execute",
    "planning.commands.view",
    "planning.commands.warmup",
    "planning.commands.export",
    "planning.commands.block",
]


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors exit with code 2 and one line."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: {message}\n")  # "harvest-arm fk: ..."
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every registered subcommand."""
    parser = _Parser(
        prog="harvest-arm",
        description="Motion and picking controller for fruit-harvesting robot arms.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


# A value such as "-2,0,1" (a comma list whose first number is negative).
_NEGATIVE_LIST = re.compile(r"^-\.?\d[\d.eE+-]*(,[-+]?\.?\d[\d.eE+-]*)+$")


def join_negative_lists(argv: list[str]) -> list[str]:
    """``--flag -2,0,1`` becomes ``--flag=-2,0,1``: argparse would read the value as a flag."""
    out: list[str] = []
    for token in argv:
        prev = out[-1] if out else ""
        if _NEGATIVE_LIST.match(token) and prev.startswith("--") and "=" not in prev:
            out[-1] = f"{prev}={token}"
        else:
            out.append(token)
    return out


def run(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the command; returns the exit code."""
    from arm.compile_notice import install_compile_notice
    from arm.errors import HarvestArmError, InvalidInput

    parser = build_parser()
    args = parser.parse_args(join_negative_lists(sys.argv[1:] if argv is None else list(argv)))
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "run", None):
        parser.print_help()
        return 2
    notice = install_compile_notice()  # one line (and a spinner) while numba compiles
    try:
        return int(args.run(args) or 0)
    except InvalidInput as error:
        sys.stderr.write(f"error: {error}\n")
        return 2
    except HarvestArmError as error:
        sys.stderr.write(f"error: {error}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except OSError as error:
        if args.verbose:
            logging.exception("%s failed", args.command)
        if error.filename is not None:  # a path the user gave that cannot be read or written
            sys.stderr.write(f"error: {error.filename}: {error.strerror or error}\n")
            return 2
        sys.stderr.write(f"error: {error}\n")
        return 1
    except Exception as error:  # a bug: one line, the traceback only with -v
        if args.verbose:
            logging.exception("%s failed", args.command)
        detail = " ".join(str(error).split()) or "no message"
        hint = "" if args.verbose else " (run with -v for the traceback)"
        sys.stderr.write(f"error: internal error in {args.command}: {type(error).__name__}: ")
        sys.stderr.write(f"{detail}{hint}\n")
        return 1
    finally:
        notice.close()


def main() -> None:
    """Console-script entry point.

    Exits through ``os._exit`` after flushing so that native extensions holding Python
    callbacks (OMPL's nanobind bindings) cannot print leak warnings at interpreter teardown.
    """
    if sys.argv[1:2] == ["bench"]:
        # Benchmarks pin to one core: BLAS must not start threads on others, and its thread
        # count is fixed when numpy loads, so set it before any command module imports numpy.
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
    code = run()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # `python -m planning.cli ...`, as the tests run it
    main()
