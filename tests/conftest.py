"""Shared fixtures: bundled scenarios and a way to vary their parameters."""

from __future__ import annotations

import copy

import pytest

from drake_prepush.scenario import load_scenario, scenario_from_dict


def vary(scenario, **changes):
    """A copy of `scenario` with dotted fields changed, e.g. vary(s, **{"grasp.friction_budget_N": 1e6}).

    Goes through the YAML-level dict so every derived quantity (contacts, centre of mass,
    pad region) is recomputed exactly as when loading a file. The copy is renamed NAME_varied (unless
    "name" is among the changes): a changed scenario under a bundled name fails `prepush check`.
    """
    data = copy.deepcopy(scenario.to_dict())
    data["name"] = f"{scenario.name}_varied"
    for dotted, value in changes.items():
        *path, key = dotted.split(".")
        target = data
        for part in path:
            target = target[int(part)] if part.isdigit() else target[part]
        target[key] = value
    if "object.vertices" in changes:
        data["object"].pop("pieces", None)
        data["object"].pop("center_of_mass", None)
    return scenario_from_dict(data, f"{scenario.name} (varied)")


@pytest.fixture(scope="session")
def square():
    return load_scenario("square")


@pytest.fixture(scope="session")
def t_shape():
    return load_scenario("t_shape")


@pytest.fixture(scope="session")
def l_shape():
    return load_scenario("l_shape")
