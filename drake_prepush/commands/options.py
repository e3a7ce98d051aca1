"""Checks of command-line values shared by the commands, each failing with one InputError line
that names the option, the value and what was expected.

Method-specific options of `prepush plan` have argparse default None, so "was it given?" is
known: `apply_method_options` refuses one that does not apply to the chosen method (the same
way for every method) and fills in the defaults of the ones that do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drake_prepush.errors import InputError

# Kept in step with scenario.MAX_STEPS (tests/commands check): this module is imported for --help,
# which must not pay for numpy, shapely and the scenario loader.
MAX_STEPS = 60


def quote(value, limit: int = 200) -> str:
    """files.quote, imported when an error is raised (files pulls in numpy and yaml)."""
    from drake_prepush.files import quote as quote_value
    return quote_value(value, limit)

MAX_BUDGET_S = 24 * 3600.0    # a time budget beyond a day is a typo, not a plan
MAX_REPEATS = 100             # restarts, polishes: each is a full NLP solve
MAX_ITERATIONS = 100_000      # major iterations of one solve
MAX_NODES = 10_000_000        # RRT tree nodes
MAX_INSTANCES = 10_000        # compare instances: each solves the MINLP (up to --bnb-time + --scip-time)


@dataclass(frozen=True)
class MethodOption:
    dest: str            # argparse destination
    flag: str            # as typed
    methods: tuple       # the --method values it applies to
    default: object      # the value used when it is not given, or a dict of one per method

    def default_for(self, method: str):
        return self.default.get(method) if isinstance(self.default, dict) else self.default


def apply_method_options(args, table, method_attr: str = "method") -> None:
    """InputError for an option given that does not apply to args.<method_attr>; else the default
    for each option not given (None)."""
    method = getattr(args, method_attr)
    for option in table:
        value = getattr(args, option.dest, None)
        if value is None:
            setattr(args, option.dest, option.default_for(method))
        elif method not in option.methods:
            shown = option.flag if value is True else f"{option.flag} {quote(value)}"
            raise InputError(f"{shown}: applies to --method {' or '.join(option.methods)} only "
                             f"(this run uses --method {method})")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def require_seed(value, flag: str = "--seed") -> None:
    if value is not None and (not isinstance(value, int) or value < 0):
        raise InputError(f"{flag} {quote(value)}: expected a non-negative integer")


def require_positive(value, flag: str, what: str = "a positive number", maximum: float | None = None) -> None:
    """Finite and > 0 (and <= maximum when given); None (not given, no default) passes."""
    if value is None:
        return
    ok = _is_number(value) and math.isfinite(value) and value > 0 and (maximum is None or value <= maximum)
    if not ok:
        bound = f" up to {maximum:g}" if maximum is not None else ""
        raise InputError(f"{flag} {quote(value)}: expected {what}{bound}")


def require_fraction(value, flag: str, what: str = "a probability in [0, 1]") -> None:
    if value is not None and not (_is_number(value) and math.isfinite(value) and 0.0 <= value <= 1.0):
        raise InputError(f"{flag} {quote(value)}: expected {what}")


def require_count(value, flag: str, minimum: int = 0, maximum: int | None = None) -> None:
    if value is None:
        return
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise InputError(f"{flag} {quote(value)}: expected an integer >= {minimum}")
    if maximum is not None and value > maximum:
        raise InputError(f"{flag} {quote(value)}: expected an integer in [{minimum}, {maximum}]")


def parse_steps(text, flag: str = "--steps") -> int | None:
    """N push segments from the command line: an integer in [1, MAX_STEPS], or None."""
    if text is None:
        return None
    try:
        value = int(str(text).strip())
    except ValueError:
        raise InputError(f"{flag} {quote(text)}: expected an integer N in [1, {MAX_STEPS}]") from None
    if value < 1:
        raise InputError(f"{flag} {quote(text)}: expected an integer N in [1, {MAX_STEPS}]")
    if value > MAX_STEPS:
        raise InputError(f"{flag} {quote(text)}: at most {MAX_STEPS} push segments are supported "
                         f"(expected an integer N in [1, {MAX_STEPS}])")
    return value
