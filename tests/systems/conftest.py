"""Fixtures for the simulation tests: scenarios and built stations, shared by the whole session.

A station (its diagram) can serve several executors: each Executor makes its own Simulator and
context, and Executor.initialise restarts the station's pad trajectory, so runs on a shared station
are those on a fresh one.
"""

import functools

import pytest

from drake_prepush.scenario import load_scenario


@pytest.fixture(scope="session")
def square():
    return load_scenario("sim_square")


@pytest.fixture(scope="session")
def station_of():
    """station_of(name): the built station of the bundled scenario `name`, built once per session."""
    from drake_prepush.systems.station import build_station

    @functools.cache
    def build(name: str):
        return build_station(load_scenario(name))
    return build
