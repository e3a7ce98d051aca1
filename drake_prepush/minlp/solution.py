"""Values of a program's variables at a solution vector: the GetSolution of branch-and-bound's and
SCIP's results and of a polished leaf, in one place."""

from __future__ import annotations

import numpy as np
from pydrake.symbolic import Variable


def solution_getter(decision_variables, values: np.ndarray):
    """`get(variables)`: the value of a Variable (a float) or of an array of them (an array of floats)
    in `values`, which follow `decision_variables` (a program's decision_variables() order)."""
    index = {v.get_id(): i for i, v in enumerate(decision_variables)}

    def get(variables):
        if isinstance(variables, Variable):
            return float(values[index[variables.get_id()]])
        array = np.asarray(variables, dtype=object)
        return np.vectorize(lambda v: values[index[v.get_id()]], otypes=[float])(array)

    return get
