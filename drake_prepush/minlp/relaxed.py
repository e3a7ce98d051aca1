"""The continuous copy of a mixed-integer Drake program that branch-and-bound solves at its nodes
(binaries boxed in [0, 1], every evaluator re-bound, not re-built), its one-hot groups, and the local
NLP solver of the node problems."""

from __future__ import annotations

import numpy as np
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver
from pydrake.symbolic import Variable

from drake_prepush.files import quote


def make_solver(name: str):
    """The local NLP solver for node problems: 'snopt' or 'ipopt'. Raises ValueError otherwise."""
    solvers = {"snopt": SnoptSolver, "ipopt": IpoptSolver}
    if name not in solvers:
        raise ValueError(f"solver = {quote(name)}: expected one of {', '.join(solvers)}")
    solver = solvers[name]()
    if not solver.available() or not solver.enabled():
        raise ValueError(f"solver {quote(name)} is not available in this Drake build")
    return solver


class RelaxedProgram:
    """A continuous copy of a program whose binaries are boxed in [0, 1] (bounds adjustable).

    `variables[i]` is the copy of `original.decision_variables()[i]`; `binary_index`
    lists the positions of the original binary variables; `set_binary_bounds`
    fixes or frees them for a node.
    """

    def __init__(self, original: MathematicalProgram):
        self.original = original
        originals = list(original.decision_variables())
        self.prog = MathematicalProgram()
        self.variables = self.prog.NewContinuousVariables(len(originals), "r")
        self._position = {v.get_id(): i for i, v in enumerate(originals)}
        self.binary_index = np.array([i for i, v in enumerate(originals)
                                      if v.get_type() == Variable.Type.BINARY], dtype=int)
        for binding in original.GetAllConstraints():
            self.prog.AddConstraint(binding.evaluator(), self.copies(binding.variables()))
        for binding in original.GetAllCosts():
            self.prog.AddCost(binding.evaluator(), self.copies(binding.variables()))
        self._box = self.prog.AddBoundingBoxConstraint(
            np.zeros(len(self.binary_index)), np.ones(len(self.binary_index)),
            self.variables[self.binary_index]) if len(self.binary_index) else None
        guess = np.asarray(original.GetInitialGuess(originals), dtype=float).reshape(-1)
        self.initial_guess = np.where(np.isnan(guess), 0.0, guess)
        self.groups = one_hot_groups(original, self.binary_index, self._position)

    def copies(self, variables) -> np.ndarray:
        return np.array([self.variables[self._position[v.get_id()]] for v in variables])

    def position(self, variable: Variable) -> int:
        return self._position[variable.get_id()]

    def set_binary_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        if self._box is not None:
            self._box.evaluator().set_bounds(np.asarray(lower, float), np.asarray(upper, float))


def one_hot_groups(prog: MathematicalProgram, binary_index, position) -> list[np.ndarray]:
    """Groups of binary positions tied by a linear equality sum_i b_i = 1 (e.g. Eq. 6e).

    Used for rounding (argmax within a group) and for enumeration. A binary in
    no group is rounded to the nearest integer on its own.
    """
    binaries = set(int(i) for i in binary_index)
    groups, seen = [], set()
    for binding in prog.linear_equality_constraints():
        evaluator = binding.evaluator()
        A = evaluator.GetDenseA()
        b = evaluator.lower_bound()
        indices = [position[v.get_id()] for v in binding.variables()]
        for row in range(A.shape[0]):
            used = [indices[j] for j in np.flatnonzero(np.abs(A[row]) > 0)]
            if (len(used) >= 2 and all(i in binaries for i in used)
                    and np.allclose(A[row][np.abs(A[row]) > 0], 1.0) and abs(b[row] - 1.0) < 1e-12
                    and not (set(used) & seen)):
                groups.append(np.array(sorted(used), dtype=int))
                seen.update(used)
    return groups
