"""Shared objects of the MINLP tests: exact programs of the square and their branch-and-bound solves,
built and solved once per session."""

from __future__ import annotations

from typing import NamedTuple

import pytest


class ExactInstance(NamedTuple):
    start: object           # (3,) the compare instance's start
    goal: object            # (3,) its goal
    program: object         # the exact program (exact.build_exact, N = 2)
    bnb: object             # exact.solve_exact(program, "bnb")


@pytest.fixture(scope="session")
def square_exact_n2(square):
    """square_exact_n2(seed): the exact MINLP of the square, N = 2, on compare instance `seed`
    (experiments.compare.sample_instances), and its branch-and-bound solve. Built and solved once;
    every call restores the program's initial guess as built (a SCIP solve warm-starts from it)."""
    from drake_prepush.experiments.compare import sample_instances
    from drake_prepush.minlp import exact

    built = {}

    def get(seed: int) -> ExactInstance:
        if seed not in built:
            start, goal = sample_instances(square, 1, seed)[0]
            program = exact.build_exact(square, start, goal, 2)
            guess = program.prog.initial_guess().copy()
            built[seed] = ExactInstance(start, goal, program, exact.solve_exact(program, "bnb")), guess
        instance, guess = built[seed]
        instance.program.prog.SetInitialGuessForAllVariables(guess)
        return instance
    return get
