"""Fixtures for the simulation tests."""

import pytest

from drake_prepush.scenario import load_scenario


@pytest.fixture(scope="session")
def square():
    return load_scenario("sim_square")
