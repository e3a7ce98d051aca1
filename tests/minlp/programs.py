"""Small mixed-integer test programs shared by the branch-and-bound and SCIP tests."""

import numpy as np
from pydrake.solvers import MathematicalProgram


def one_hot_program(binaries: int, continuous: int, low: float = -1.0, high: float = 1.0):
    """(prog, b, x): `binaries` binaries that sum to one and `continuous` variables in [low, high]."""
    prog = MathematicalProgram()
    b = prog.NewBinaryVariables(binaries, "b")
    x = prog.NewContinuousVariables(continuous, "x")
    prog.AddBoundingBoxConstraint(low, high, x)
    prog.AddLinearEqualityConstraint(np.ones((1, binaries)), [1.0], b)
    return prog, b, x
