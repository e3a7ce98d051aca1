"""experiments.pairs: the benchmark's seeded pairs and its table (the benchmark itself is never a timed test)."""

from __future__ import annotations

import numpy as np

from drake_prepush import mechanics
from drake_prepush.experiments.pairs import ObjectResult, draw_pairs, table
from drake_prepush.scenario import load_scenario


def test_pairs_are_seeded_anywhere_on_the_region_and_held():
    scenario = load_scenario("u_shape")
    pairs = draw_pairs(scenario, 6, seed=3)
    again = draw_pairs(scenario, 6, seed=3)
    assert len(pairs) == 6 and all(np.array_equal(a, c) and np.array_equal(b, d)
                                   for (a, b), (c, d) in zip(pairs, again))
    assert not np.array_equal(pairs[0][0], draw_pairs(scenario, 1, seed=4)[0][0])
    poses = np.array([pose for pair in pairs for pose in pair])
    assert np.all(scenario.pad_region.contains(poses[:, :2]))
    assert np.all(np.abs(poses[:, 2]) <= scenario.problem.theta_limit_rad)
    assert all(mechanics.grasp_margin(scenario, pose[:2]) > 0 for pose in poses)
    # Both ends anywhere: over the three pieces of the U, not only one.
    pieces = {int(np.flatnonzero(scenario.pad_region.cover_membership(p))[0]) for p in poses}
    assert len(pieces) >= 2


def test_table_states_ratios_to_the_main_job_measured_in_the_run():
    result = ObjectResult("u_shape", cpu_s=[0.2, 0.4, 1.0], reached=[True, True, False], legs=[0, 3, 3],
                          long_cpu_s=[3.0, 1.0], short_cpu_s=[0.5, 0.5], long_iteration_limit=1,
                          long_reached=[True, True], short_reached=[False, True])
    lines = table([result], main_cpu=[0.1, 0.2, 0.3])
    row = lines[1].split()
    assert row[:5] == ["u_shape", "2/3", "2", "0.40", "1.00"]
    # N = 30 / N = 3: the median of 6x and 2x, and the worst
    assert row[5:9] == ["2.0x", "5.0x", "4.0x", "(6.0x)"] and row[9] == "1/2"
    assert "median CPU 0.200 s over 3 interleaved runs" in lines[-1]
