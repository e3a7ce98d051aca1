"""The `prepush` command: one entry point, one subcommand per job.

Each subcommand lives in its own module, which provides
``add_arguments(parser)`` and ``run(args) -> int``. Only the module of the
subcommand on the command line is imported, and a module's top level imports
only argparse-level things (its solvers, numpy and Drake are imported inside
run()), so `prepush --help` and `prepush plan --help` answer at once.

Exit codes, the same for every command: 0 success; 1 a result that does not
meet its goal (a plan that does not reach epsilon, also when `prepush check`
finds the plan file valid; a simulation that misses 6e-3 or drops the object);
2 bad input or a failed solve.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

from drake_prepush.errors import PrepushError

# (subcommand, module, one-line help). Add a row when you add a subcommand.
COMMANDS = [
    ("scenarios", "drake_prepush.commands.scenarios", "list the bundled scenarios, or copy one as the start of your own"),
    ("cones", "drake_prepush.commands.cones", "print the motion cones of every pusher at a pad position"),
    ("plan", "drake_prepush.commands.plan", "plan pushes from a start to a goal pad pose and write a checked plan file"),
    ("check", "drake_prepush.commands.check", "re-verify a plan file against its bundled (or trusted) scenario"),
    ("view", "drake_prepush.commands.view", "show a plan in Meshcat (animated), or write it as a standalone HTML"),
    ("compare", "drake_prepush.commands.compare", "compare the relaxation with the exact mixed-integer program on seeded instances"),
    ("simulate", "drake_prepush.commands.simulate", "execute a plan on the simulated Panda and compare with the plan"),
    ("experiment", "drake_prepush.commands.experiment", "run an experiment of the evaluation: CSV, figure and table"),
]

# Said word for word in this module's docstring and in README.md (tests/test_cli_help.py checks).
EXIT_CODES = ("Exit codes, the same for every command: 0 success; 1 a result that does not meet its goal (a plan "
              "that does not reach epsilon, also when `prepush check` finds the plan file valid; a simulation "
              "that misses 6e-3 or drops the object); 2 bad input or a failed solve.")

_NEGATIVE_NUMBERS = re.compile(r"^-\.?\d[\d.,eE+-]*$")
_QUOTED = re.compile(r"'([^']{81,})'")


class _Version(argparse.Action):
    """--version: the installed package's version, looked up only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata
        try:
            version = metadata.version("drake_prepush")
        except metadata.PackageNotFoundError:      # a source tree that was never installed
            from drake_prepush import __version__ as version
        print(f"prepush (drake_prepush) {version}")
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """argparse with its own messages clipped (`files.clip`): a 5000-digit --seed is not echoed whole.
    Subcommand parsers are of the same class (add_subparsers uses the parent's)."""

    def error(self, message):
        from drake_prepush.files import QUOTE_CHARS, clip
        # Each quoted value cut to 80 characters (argparse quotes them '...'), the line to 400, so the
        # expected values after a long one ("choose from ...") stay on the line.
        message = _QUOTED.sub(lambda match: repr(clip(match.group(1), 80)), message)
        super().error(clip(message, 2 * QUOTE_CHARS))


def _selected(argv) -> str | None:
    """The subcommand named on the command line: its first word that is not an option."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with `argv`, only the subcommand it names is imported and given its options."""
    parser = _Parser(
        prog="prepush", description="Probabilistic prehensile pushing on Drake.", epilog=EXIT_CODES)
    parser.add_argument("--version", action=_Version, help="print the package version and exit")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.subcommand_parsers = {}
    chosen = None if argv is None else _selected(argv)
    for name, module_name, help_text in COMMANDS:
        if argv is not None and name != chosen:
            subparsers.add_parser(name, help=help_text)   # listed in --help; never run
            continue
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


class _ClosablePipe:
    """stdout that survives its reader going away (`prepush plan ... | head`): the first BrokenPipeError
    points file descriptor 1 at /dev/null and every later write is dropped, so the command still writes
    its files and exits with its own code instead of a traceback half-way."""

    def __init__(self, stream):
        self._stream, self._gone = stream, False

    def _lost(self) -> None:
        self._gone = True
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
        except (OSError, ValueError):
            pass

    def write(self, text: str) -> int:
        if not self._gone:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._lost()
        return len(text)

    def flush(self) -> None:
        if not self._gone:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._lost()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    # A file name that is not UTF-8 (argv decodes it with surrogates) must not fail a print.
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    if not isinstance(sys.stdout, _ClosablePipe) and hasattr(sys.stdout, "fileno"):
        sys.stdout = _ClosablePipe(sys.stdout)
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args, extra = parser.parse_known_args(argv)
    if extra:   # reported by the subcommand's parser: "prepush plan: error: ...", like its other errors
        words = " ".join(f"'{word}'" if len(word) > 80 else word for word in extra)
        parser.subcommand_parsers.get(args.command, parser).error(f"unrecognized arguments: {words}")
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
