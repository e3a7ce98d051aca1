"""Shared objects of the NLP tests, built once per session: the square's default plan and margin plan,
and the small programs several tests only read."""

from __future__ import annotations

import pytest

from drake_prepush import nlp

SQUARE_START = [0.015, -0.012, 0.05]
MARGIN = 0.1


@pytest.fixture(scope="session")
def square_plan_and_log(square):
    """(plan, info, solve log): the square's default plan, planned with solver.SOLVE_LOG on."""
    from drake_prepush.nlp import solver

    assert solver.SOLVE_LOG is None
    solver.SOLVE_LOG = log = []
    try:
        plan, info = nlp.plan_nlp(square, start=SQUARE_START)
    finally:
        solver.SOLVE_LOG = None
    return plan, info, log


@pytest.fixture(scope="session")
def square_plan(square_plan_and_log):
    plan, info, _ = square_plan_and_log
    return plan, info


@pytest.fixture(scope="session")
def margin_plan(square):
    return nlp.plan_nlp(square, start=SQUARE_START, options=nlp.Options(force_margin=MARGIN))


@pytest.fixture(scope="session")
def square_one_step(square):
    """The transcribed (xi, p, P) program of the square, N = 1 (its terms are read, never solved)."""
    return nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=1))


@pytest.fixture(scope="session")
def square_two_steps(square):
    """The transcribed (xi, p, P) program of the square, N = 2 (read; set_problem only moves its boxes)."""
    return nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=2))
