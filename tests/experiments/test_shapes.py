"""experiments.shapes: the held-out shapes of scripts/bench_shapes.py load, are seeded, and the summary counts."""

from __future__ import annotations

import numpy as np
import shapely

from drake_prepush.experiments.shapes import FAMILIES, random_shapes, shape_scenario, summary


def test_every_family_draws_a_simple_polygon_that_loads_and_seeds_repeat():
    for seed in (0, 1):
        shapes = random_shapes(seed)
        assert [name.split("-")[0] for name in shapes] == list(FAMILIES)
        for name, vertices in shapes.items():
            assert shapely.Polygon(vertices).is_valid
            scenario = shape_scenario(name, vertices)
            assert scenario.pad_region.shape.area > 0
        again = random_shapes(seed)
        assert all(np.array_equal(shapes[n], again[n]) for n in shapes)
    assert not np.array_equal(random_shapes(0)["star-0"], random_shapes(1)["star-1"])


def test_a_family_drawn_alone_is_the_same_shape_and_an_unknown_family_is_refused():
    import pytest

    from drake_prepush.errors import InputError

    alone = random_shapes(3, ["bar", "triangle"])
    assert list(alone) == ["bar-3", "triangle-3"]
    assert all(np.array_equal(alone[name], random_shapes(3)[name]) for name in alone)
    bar = shapely.Polygon(alone["bar-3"])
    assert bar.minimum_rotated_rectangle.area == pytest.approx(bar.area)   # a rectangle...
    edge = np.diff(alone["bar-3"][:2], axis=0)[0]
    assert 0 < abs(np.arctan2(edge[1], edge[0])) <= 0.3                     # ...tilted: corner contacts
    with pytest.raises(InputError, match="families = \\['bars'\\]: expected names among star, blob"):
        random_shapes(0, ["bars"])


def test_summary_counts_reached_and_checked_pairs_per_family():
    rows = [{"shape": "star-0", "pair": 0, "reached": True, "check_ok": True, "cpu_s": 1.0},
            {"shape": "star-0", "pair": 1, "reached": False, "check_ok": True, "cpu_s": 3.0},
            {"shape": "comb-0", "pair": -1, "error": "does not load"}]
    lines = summary(rows)
    star = next(line for line in lines if line.startswith("star"))
    assert star.split()[:4] == ["star", "1/1", "1/2", "2/2"] and star.split()[-2:] == ["2.00", "3.00"]
    assert next(line for line in lines if line.startswith("comb")).split()[:2] == ["comb", "0/1"]


def test_a_missed_pair_is_witnessed_by_the_closer_of_rrt_and_a_long_horizon(monkeypatch, square):
    from drake_prepush import planners
    from drake_prepush.experiments import shapes

    calls = []

    def plan(method, problem, budget_s):
        calls.append((method, problem.steps if problem.steps_given else None, budget_s))
        reached = method == "nlp"
        return {"reached": reached, "goal_distance": 1e-6 if reached else 1e-2, "num_steps": problem.steps}, {}

    monkeypatch.setattr(planners, "plan", plan)
    found = shapes.witness(square, [0.0, 0.0, 0.0], [0.01, 0.0, 0.0], 5.0)
    assert found == {"reached": True, "d": 1e-6, "by": "nlp N=30"}
    assert calls == [("rrt", None, 5.0), ("nlp", shapes.WITNESS_STEPS, 5.0)]
    rows = [{"shape": "star-0", "pair": 0, "reached": False, "check_ok": True, "cpu_s": 1.0, "witness": found},
            {"shape": "star-0", "pair": 1, "reached": False, "check_ok": True, "cpu_s": 2.0,
             "witness": {"reached": False, "d": 1e-2, "by": "rrt"}}]
    star = next(line for line in summary(rows) if line.startswith("star"))
    assert star.split()[-1] == "1/2" and "another planner reached" in summary(rows)[0]


def test_a_shape_whose_neck_splits_its_pad_region_gets_a_problem_in_one_part():
    # Two lobes and a 1 cm neck (narrower than the 2 cm pad): the problem's point lies in a part.
    dumbbell = [[-0.08, -0.03], [-0.02, -0.03], [-0.02, -0.005], [0.02, -0.005], [0.02, -0.03], [0.08, -0.03],
                [0.08, 0.03], [0.02, 0.03], [0.02, 0.005], [-0.02, 0.005], [-0.02, 0.03], [-0.08, 0.03]]
    scenario = shape_scenario("dumbbell", dumbbell)
    assert len(scenario.pad_region.parts) == 2
    assert scenario.pad_region.contains(np.atleast_2d(scenario.problem.start[:2]))[0]


def test_every_method_plans_the_same_pairs_and_the_summary_has_a_row_each(monkeypatch):
    import pytest

    from drake_prepush import planners
    from drake_prepush.errors import InputError
    from drake_prepush.experiments import shapes

    calls = []

    def plan(method, problem, budget_s):
        calls.append((method, tuple(problem.start), tuple(problem.goal), budget_s))
        return {"reached": method == "nlp", "goal_distance": 1e-6, "num_steps": 3, "segments": []}, {}

    monkeypatch.setattr(planners, "plan", plan)
    monkeypatch.setattr(shapes, "check_plan", lambda plan: type("Verdict", (), {"ok": True})())
    rows = shapes.run_shapes([0], 2, 4.0, progress=lambda line: None, families=["triangle"],
                             methods=["nlp", "rrt"])
    assert [c[0] for c in calls] == ["nlp", "rrt", "nlp", "rrt"] and {c[3] for c in calls} == {4.0}
    assert calls[0][1:3] == calls[1][1:3] and calls[2][1:3] == calls[3][1:3] != calls[0][1:3]
    lines = summary(rows)
    assert [line.split()[0] for line in lines[1:]] == ["triangle/nlp", "triangle/rrt"]
    assert [line.split()[2] for line in lines[1:]] == ["2/2", "0/2"]
    rows[0]["reached"] = False
    rows[0]["witness"] = {"reached": True, "d": 1e-6, "by": "rrt"}
    nlp, rrt = summary(rows)[1:]
    assert nlp.split()[-1] == "1/1" and len(rrt.split()) == len(nlp.split()) - 1   # the default planner's misses only
    with pytest.raises(InputError, match="methods = \\['rrtmc'\\]: expected names among nlp, rrt, minlp"):
        shapes.run_shapes([0], 1, 1.0, methods=["rrtmc"])
