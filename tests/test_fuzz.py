"""Hostile inputs against the command line, in process (issue 14).

Seeded cases (tests/fuzz_inputs.py, fuzz_args.py, fuzz_plans.py): scenario files, command-line
arguments and plan files for `check` and `simulate`. Every case asserts that no exception escapes
`drake_prepush.cli.main` (argparse's SystemExit(2) aside), that it finishes within TIME_LIMIT_S,
and its expected outcome: one clear "prepush CMD: error:" line with exit code 2, a tampered plan
rejected (exit 1 or 2), or (inputs that later work makes valid) just no traceback.

No case plans, compares, runs an experiment or simulates: those entry points are replaced by
sentinels that fail the case, so a validation gap shows up as a failure instead of a long run.
"""

from __future__ import annotations

import functools
import signal
from contextlib import contextmanager

import pytest

from drake_prepush import cli
from tests.fuzz_args import argument_cases
from tests.fuzz_inputs import SECOND_SEED, in_family, scenario_cases
from tests.fuzz_plans import plan_cases

TIME_LIMIT_S = 20
LONGEST_LINE = 1000       # characters: values are quoted to 200, paths and the message add some


class CaseTimeout(BaseException):
    """Raised by the alarm: a BaseException, so no `except Exception` in the code under test hides it."""


class WouldRunWork(BaseException):
    """A sentinel entry point was reached: the case got past every check into real work."""


@contextmanager
def time_limit(seconds: float):
    def alarm(signum, frame):
        raise CaseTimeout(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@functools.cache
def _parser_of(command):
    """cli.build_parser's parser for a command line whose subcommand is `command` (None: no known one),
    built once: it depends on nothing else, and parsing leaves it as it was."""
    return BUILD_PARSER([] if command is None else [command])


BUILD_PARSER = cli.build_parser
COMMAND_NAMES = {name for name, _, _ in cli.COMMANDS}


@pytest.fixture
def no_work(monkeypatch):
    """Planners, compare, experiments and the simulator station replaced by sentinels; cli.main's parser
    built once per subcommand (building it costs more than most cases)."""
    from drake_prepush import planners

    def parser(argv=None):
        chosen = cli._selected(argv)
        return _parser_of(chosen if chosen in COMMAND_NAMES else None)

    monkeypatch.setattr(cli, "build_parser", parser)
    from drake_prepush.commands import experiment
    from drake_prepush.experiments import compare

    def sentinel(what):
        def stop(*args, **kwargs):
            raise WouldRunWork(f"reached {what}: the input passed every check")
        return stop

    monkeypatch.setattr(planners, "plan", sentinel("a planner"))
    monkeypatch.setattr(compare, "compare", sentinel("experiments.compare.compare"))
    real_runner = experiment.runner
    monkeypatch.setattr(experiment, "runner", lambda name: real_runner(name) and sentinel(f"experiment {name}"))
    try:
        from drake_prepush.systems import station
    except ImportError:
        return
    monkeypatch.setattr(station, "build_station", sentinel("the simulator station"))


def _params(cases):
    """The cases as parameters. The second seed family's cases of a category the first family has are
    marked slow: the fast tier runs every category (test_the_suite_has_400_cases_and_every_category)
    in about half the time."""
    first = {case.category for case in cases if not case.id.startswith(SECOND)}
    params = []
    for case in cases:
        marks = []
        if case.xfail:
            marks.append(pytest.mark.xfail(strict=True, reason=case.xfail))
        if case.slow or (case.id.startswith(SECOND) and case.category in first):
            marks.append(pytest.mark.slow)
        params.append(pytest.param(case, id=case.id, marks=marks))
    return params


CASES = scenario_cases() + argument_cases() + plan_cases()
# The second seed family: the same generators with another seed, so the checks meet draws they were
# never run against while being written (ids start with "s2-").
SECOND = "s2-"
CASES += in_family(scenario_cases(SECOND_SEED, SECOND) + argument_cases(SECOND_SEED, SECOND)
                   + plan_cases(SECOND_SEED, SECOND), SECOND)


def test_the_suite_has_400_cases_and_every_category():
    categories = {case.category for case in CASES}
    assert len(CASES) >= 400, len(CASES)
    assert len({case.id for case in CASES}) == len(CASES), "case ids must be unique"
    assert sum(case.id.startswith(SECOND) for case in CASES) >= 200
    for required in ("non-utf8", "huge", "alias-bomb", "deep-nesting", "huge-int", "nan-inf", "missing",
                     "wrong-type", "bad-polygon", "output-path", "bad-argument", "plan-tampered", "long-value",
                     "random-value", "plan-mutated-reject", "plan-mutated-pass"):
        assert required in categories, required
    # The fast tier (-m "not slow") has cases of every category too.
    fast = {param.values[0].category for param in _params(CASES) if not any(m.name == "slow" for m in param.marks)}
    assert fast == categories, sorted(categories - fast)


def run_main(argv) -> tuple[int, str]:
    code = None
    with time_limit(TIME_LIMIT_S):
        try:
            code = cli.main(list(argv))
        except SystemExit as exit_:           # argparse: usage, then "prepush CMD: error: ..."
            assert exit_.code == 2, f"SystemExit({exit_.code!r}) from {argv}"
            code = 2
    return code


@pytest.mark.parametrize("case", _params(CASES))
def test_hostile_input(case, tmp_path, capsys, no_work):
    for name, data in case.make().items():
        (tmp_path / name).write_bytes(data)
    argv = [part.replace("{dir}", str(tmp_path)) for part in case.argv]
    capsys.readouterr()
    code = run_main(argv)
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    if case.expect == "error" or (case.expect in ("clean", "reject") and code == 2):
        assert code == 2, f"exit {code}, expected 2; stderr: {err[-500:]!r}; stdout: {out[-300:]!r}"
        assert lines, "exit 2 with nothing on stderr"
        prefix = f"prepush {case.command}: error: "
        assert lines[-1].startswith(prefix), lines[-1][:300]
        errors = [line for line in lines if line.startswith("prepush ")]
        assert len(errors) == 1, errors
        if not lines[0].startswith("usage:"):
            assert len(lines) == 1, lines[:5]
        assert len(lines[-1]) <= LONGEST_LINE, f"{len(lines[-1])} characters: {lines[-1][:300]}..."
    elif case.expect == "reject":
        assert code == 1, f"a tampered plan was accepted (exit {code}): {out[-500:]}"
    elif case.expect == "pass":
        assert code == 0, f"a valid plan was refused (exit {code}): {out[-500:]} {err[-300:]}"
    else:
        assert code in (0, 1), f"exit {code}; stderr {err[-300:]!r}"
