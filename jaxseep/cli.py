"""``jaxseep`` command-line front end: a thin shell over the library.

Each subcommand lives beside the code it drives, in a ``_cli.py`` module exposing
``register(subparsers)``; this file only gathers them, enables float64 and turns every
``ValueError`` into a one-line message with exit code 2 (never a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys

_SUBCOMMAND_MODULES = (
    "jaxseep.analytic._cli",
    "jaxseep.plots._cli",
    "jaxseep.dem._cli",
    "jaxseep.dem._cell_cli",
    "jaxseep._sweep_cli",
    "jaxseep._calibrate_cli",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def positive_float(name: str):
    """argparse ``type=`` for a positive, finite number; the message names the option."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
        return value

    parse.__name__ = name
    return parse


def print_json(obj) -> None:
    print(json.dumps(obj, allow_nan=False))


def build_parser() -> argparse.ArgumentParser:
    from jaxseep import __version__

    parser = _Parser(prog="jaxseep", description="Seepage of particles through particle membranes: "
                     "the three-particle theory (SPEC §1) and the 2D DEM cell (SPEC §2).")
    parser.add_argument("--version", action="version", version=f"jaxseep {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in _SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:
                continue
            raise
        module.register(sub)
    return parser


def main(argv=None) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        out = args.func(args)
    except ValueError as err:
        print(f"jaxseep {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `jaxseep ... | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("jaxseep: interrupted", file=sys.stderr)
        return 130
    return int(out or 0)


if __name__ == "__main__":
    sys.exit(main())
