"""Shared fixtures: bundled scenarios and a way to vary their parameters."""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import signal
import sys
import tempfile
from types import SimpleNamespace

import pytest

from drake_prepush.scenario import load_scenario, scenario_from_dict

# A shell starts a background job (`pytest ... &` in a script) with SIGINT ignored, and an ignored signal
# stays ignored across exec: the tests that stop a server or a campaign with Ctrl-C would then wait in vain.
# Python's own handler here makes the subprocesses start with the default disposition, as from a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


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


@contextlib.contextmanager
def captured_stderr():
    """Everything written to stderr inside the block, Python's and C++'s (Drake logs to fd 2) alike:
    yields a list that holds the text once the block ends."""
    text = []
    with tempfile.TemporaryFile(mode="a+", encoding="utf-8") as sink:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        try:
            with contextlib.redirect_stderr(sink), contextlib.redirect_stdout(io.StringIO()):
                yield text
        finally:
            sink.flush()
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text.append(sink.read())


@pytest.fixture(scope="session")
def short_sim_plan(tmp_path_factory):
    """A one-push plan on sim_square (3 mm along the floor in 0.3 s), as a plan file."""
    from tests.systems.sim_plans import handmade_plan

    path = tmp_path_factory.mktemp("plan") / "short.json"
    path.write_text(json.dumps(handmade_plan(load_scenario("sim_square"), [0.0, 0.0, 0.0],
                                             [("floor", 0.003, 0.3, 0.0, 0.0)])))
    return path


@pytest.fixture(scope="session")
def short_sim_run(tmp_path_factory, short_sim_plan):
    """`prepush simulate` of the short plan with --record and --log, run once for the tests that read
    its outcome: code (exit code), err (stderr), html (the recording) and log (the log file)."""
    from drake_prepush.cli import main

    folder = tmp_path_factory.mktemp("short_run")
    html, log, plot = folder / "run.html", folder / "log.json", folder / "run.png"
    with captured_stderr() as err:
        code = main(["simulate", str(short_sim_plan), "--record", str(html), "--log", str(log), "--plot", str(plot)])
    return SimpleNamespace(code=code, err=err[0], html=html, log=log, plot=plot)
