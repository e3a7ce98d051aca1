"""`prepush cones`: the reference numbers of docs/mechanics.md through the command line."""

from __future__ import annotations

import json

import numpy as np

from drake_prepush.cli import main
from tests.test_mechanics import FLOOR_TWISTS, RIGHT_TWISTS, assert_twists_close


def run_json(capsys, *args):
    assert main(["cones", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_reproduces_the_reference_edges(capsys):
    report = run_json(capsys, "--scenario", "square", "--pad", "0,0")
    by_name = {p["name"]: p for p in report["pushers"]}
    assert report["grasp_holds"] and all(p["feasible"] for p in report["pushers"])
    assert_twists_close(by_name["floor"]["edge_twists"], FLOOR_TWISTS)
    assert_twists_close(by_name["right_wall"]["edge_twists"], RIGHT_TWISTS)
    assert by_name["floor"]["normal"] == [0.0, 1.0]
    assert by_name["floor"]["contacts"] == [[-0.05, -0.05], [0.05, -0.05]]


def test_single_pusher_and_infeasible_state(capsys):
    report = run_json(capsys, "--scenario", "t_shape", "--pad", "0.036,0", "--pusher", "right_wall")
    assert [p["name"] for p in report["pushers"]] == ["right_wall"]
    assert report["grasp_holds"] is False and report["pushers"][0]["feasible"] is False
    assert report["pushers"][0]["edge_twists"] == []


def test_table_and_plot(capsys, tmp_path):
    plot = tmp_path / "cones.png"
    assert main(["cones", "--scenario", "l_shape", "--pad", "-0.035,0.0", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert "left_wall" in out and "omega [rad/s]" in out
    assert plot.stat().st_size > 10_000


def test_unknown_pusher(capsys):
    assert main(["cones", "--pusher", "roof"]) == 2
    assert "no pusher named 'roof'" in capsys.readouterr().err
