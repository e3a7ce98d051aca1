"""The plan's data: rollout, switch count, the Eq. 6a cost, and one schema string in the whole package."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import drake_prepush
from drake_prepush.plan import SCHEMA, plan_cost, rollout, switch_count


def test_rollout_helper():
    states = rollout([0, 0, 0], [[1, 0, 0], [0, 2, 1]], [0.5, 0.25])
    np.testing.assert_allclose(states, [[0, 0, 0], [0.5, 0, 0], [0.5, 0.5, 0.25]])


def test_switch_count_counts_changes_only():
    assert switch_count([]) == 0 and switch_count([2]) == 0
    assert switch_count([0, 0, 1, 1, 0]) == 2
    assert switch_count(np.array([3, 1, 3])) == 2


def test_plan_cost_is_eq_6a_of_the_rollout(two_push_plan):
    weights, states = two_push_plan["weights"], np.array(two_push_plan["states"])
    path = sum(math.hypot(*(b[:2] - a[:2])) for a, b in zip(states[:-1], states[1:]))
    expected = two_push_plan["goal_distance"] + weights["lambda_p"] * path + weights["lambda_kl"] * 1
    assert plan_cost(two_push_plan) == pytest.approx(expected, rel=1e-12)


def test_the_schema_string_is_defined_once_in_the_package():
    package = Path(drake_prepush.__file__).parent
    literals = [path.relative_to(package).as_posix() for path in sorted(package.rglob("*.py"))
                for node in ast.walk(ast.parse(path.read_text()))
                if isinstance(node, ast.Constant) and node.value == SCHEMA]
    assert literals == ["plan/model.py"]
