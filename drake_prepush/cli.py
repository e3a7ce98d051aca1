"""The `prepush` command: one entry point, one subcommand per job.

Each subcommand lives in its own module, which provides
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only
when their subcommand runs, so `prepush cones` does not pay for the simulator.

Exit codes: 0 success, 1 a result was produced but does not meet its goal,
2 bad input or a failed solve.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from drake_prepush.errors import PrepushError

# (subcommand, module, one-line help). Add a row when you add a subcommand.
COMMANDS = [
    ("cones", "drake_prepush.commands.cones", "print the motion cones of every pusher at a pad position"),
    ("plan", "drake_prepush.commands.plan", "plan pushes from a start to a goal pad pose and write a checked plan file"),
    ("check", "drake_prepush.commands.check", "re-verify a plan file from its contents alone"),
    ("compare", "drake_prepush.commands.compare", "compare the relaxation with the exact mixed-integer program on seeded instances"),
    ("simulate", "drake_prepush.commands.simulate", "execute a plan on the simulated Panda and compare with the plan"),
    ("experiment", "drake_prepush.commands.experiment", "run an experiment of the evaluation: CSV, figure and table"),
]


_NEGATIVE_NUMBERS = re.compile(r"^-\.?\d[\d.,eE+-]*$")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prepush", description="Probabilistic prehensile pushing on Drake.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.subcommand_parsers = {}
    for name, module_name, help_text in COMMANDS:
        module = importlib.import_module(module_name)
        sub = subparsers.add_parser(name, help=help_text, description=module.__doc__,
                                    formatter_class=argparse.RawDescriptionHelpFormatter)
        # Let "--start -0.02,0.01,0" pass: argparse otherwise takes a value that starts with
        # "-" and holds a comma for an option.
        sub._negative_number_matcher = _NEGATIVE_NUMBERS
        module.add_arguments(sub)
        sub.set_defaults(_run=module.run)
        parser.subcommand_parsers[name] = sub
    return parser


def main(argv: list[str] | None = None) -> int:
    # A file name that is not UTF-8 (argv decodes it with surrogates) must not fail a print.
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:   # reported by the subcommand's parser: "prepush plan: error: ...", like its other errors
        from drake_prepush.files import clip
        parser.subcommand_parsers.get(args.command, parser).error(f"unrecognized arguments: {clip(' '.join(extra))}")
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args))
    except PrepushError as error:
        print(f"prepush {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"prepush {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
