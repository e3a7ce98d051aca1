"""The default pipeline (best-first search over pusher sequences), the paper's pipeline, budget, progress."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import clock as clocks, nlp
from drake_prepush.errors import InputError
from drake_prepush.nlp import search
from drake_prepush.plan import check_plan


def test_paper_pipeline_polishes_the_eq10_rounding_once_and_is_deterministic(square):
    # The default problem: the Eq. 10 rounding misses, and the paper's pipeline keeps that honestly.
    first, info = nlp.plan_nlp(square, pipeline="paper")
    second, _ = nlp.plan_nlp(square, pipeline="paper")
    assert first["pipeline"] == "paper" and first["kept"] in ("rounded", "polished-eq10")
    assert [s["pusher"] for s in first["segments"]] == info["chosen"]               # Eq. 10
    assert first["solves"] in (3, 4) and first["candidates"] == 0 and first["attempts"] == 1
    assert first["states"] == second["states"] and first["goal_distance"] == second["goal_distance"]
    assert check_plan(first).ok


def test_search_reaches_where_the_eq10_rounding_misses(square):
    paper, _ = nlp.plan_nlp(square, pipeline="paper")
    plan, info = nlp.plan_nlp(square)
    assert not paper["reached"] and plan["reached"] and check_plan(plan).ok
    assert plan["pipeline"] == "search" and plan["kept"] != "polished-eq10"
    assert plan["candidates"] >= 2 and plan["solves"] >= plan["candidates"] + 2   # blend and relaxed solve
    assert info["kept"] == plan["kept"] and info["solves"] == plan["solves"]


def test_a_spent_budget_returns_the_best_plan_so_far_and_says_so(square):
    plan, info = nlp.plan_nlp(square, budget_s=1e-3)
    assert not plan["reached"]
    assert plan["status"] == f"budget exhausted: best found d = {plan['goal_distance']:.3g}"
    assert plan["kept"] == "rounded" and plan["candidates"] == 0    # the relaxed solve ran, nothing after it
    assert check_plan(plan).ok


def test_progress_lines_name_stage_candidates_best_distance_and_time(square, monkeypatch):
    monkeypatch.setattr(clocks, "PROGRESS_AFTER_S", 0.0)
    monkeypatch.setattr(clocks, "PROGRESS_EVERY_S", 0.0)
    lines = []
    plan, _ = nlp.plan_nlp(square, progress=lines.append)
    assert len(lines) == plan["candidates"] >= 2
    assert lines[0].startswith("nlp: polish eq10, 0 candidates tried, best d = ")
    assert all("candidates tried, best d = " in line and line.endswith(" s") for line in lines)
    silent, _ = nlp.plan_nlp(square)   # the library default prints nothing (no callback)
    assert silent["states"] == plan["states"]


def test_clock_budget_and_reports():
    clock = clocks.Clock(None, None)
    assert not clock.exhausted() and clock.remaining() == np.inf
    lines = []
    clock = clocks.Clock(1e-9, lines.append)
    assert clock.exhausted() and clock.remaining() <= 0
    clock.report("stage", 1, 0.5)
    assert lines == []                  # nothing before PROGRESS_AFTER_S
    clock.next_report = 0.0
    clock.report("stage", 1, 0.5)
    assert len(lines) == 1 and "stage, 1 candidates tried, best d = 5.00e-01" in lines[0]


def test_cpu_budgets_count_this_process_cpu_seconds_not_the_wall_clock():
    """Inside `cpu_budgets` a budget runs out on CPU seconds: a sleep spends wall time only. Outside, the
    wall clock again."""
    import time

    with clocks.cpu_budgets():
        clock = clocks.Clock(0.05, None)
        time.sleep(0.15)
        assert not clock.exhausted() and clocks.now() == pytest.approx(time.process_time(), abs=0.01)
        spent = time.process_time() + 0.06
        while time.process_time() < spent:
            pass
        assert clock.exhausted()
    clock = clocks.Clock(0.05, None)
    time.sleep(0.06)
    assert clock.exhausted()


def test_child_source_takes_the_parent_and_the_changed_segment_from_the_relaxation():
    rng = np.random.default_rng(0)
    N, M = 3, 4
    relaxed = {"xi": rng.random((N, M, 3)), "lam": rng.random((N, M, 4)), "p": np.full((N, M), 0.25),
               "speed": rng.random((N, M)), "P": rng.random((N + 1, 3)), "T": 1.0}
    parent = {"xi": rng.random((N, 1, 3)), "lam": rng.random((N, 1, 4)), "speed": rng.random((N, 1)),
              "P": rng.random((N + 1, 3)), "T": 1.5}
    source = search.child_source(relaxed, parent, (0, 1, 2), 1, 3)
    assert source["T"] == 1.5 and np.array_equal(source["P"], parent["P"])
    for n, m in ((0, 0), (2, 2)):
        assert np.array_equal(source["lam"][n, m], parent["lam"][n, 0]) and source["p"][n, m] == 1.0
        assert source["speed"][n, m] == parent["speed"][n, 0]
    assert np.array_equal(source["lam"][1, 3], relaxed["lam"][1, 3]) and source["p"][1, 3] == 1.0
    assert source["speed"][1, 3] == relaxed["speed"][1, 3]
    assert relaxed["p"][1, 3] == 0.25     # the relaxed solution itself is unchanged


def test_switch_nats_is_the_kl_weight_over_the_entropy_weight(square):
    weights = square.weights
    assert search.switch_nats(weights) == pytest.approx(weights.lambda_kl / weights.lambda_e)
    assert search.switch_nats(weights.__class__(**{**weights.__dict__, "lambda_kl": 0.0})) == 0.0


@pytest.mark.parametrize("kwargs, message", [
    ({"pipeline": "cascade"}, "pipeline 'cascade': expected one of search, paper"),
    ({"budget_s": 0.0}, "budget_s = 0.0: expected a positive number of seconds or None"),
    ({"budget_s": float("nan")}, "budget_s = nan"),
    ({"restarts": -1}, "restarts = -1: expected an integer >= 0"),
])
def test_bad_search_arguments_are_refused(square, kwargs, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        nlp.plan_nlp(square, **kwargs)


def test_switch_polishes_search_on_past_the_first_plan_for_a_lower_cost(square):
    # prepush compare --seed 2, instance 4: the first plan that reaches the goal switches twice; going
    # on (sequences whose switches alone cost less than that plan) finds one with a switch fewer. (Instance
    # 3, used before, now gets a one-switch plan first: the search polishes every root before any neighbour.)
    from drake_prepush.experiments.compare import sample_instances
    from drake_prepush.plan import plan_cost, switch_count

    start, goal = sample_instances(square, 5, 2)[4]
    first, _ = nlp.plan_nlp(square, start, goal, steps=3)
    better, _ = nlp.plan_nlp(square, start, goal, steps=3, switch_polishes=4)
    assert first["reached"] and better["reached"] and check_plan(better).ok
    assert switch_count([s["pusher"] for s in first["segments"]]) >= 1
    assert plan_cost(better) < plan_cost(first) - 0.05        # one lambda_kl = 0.1 switch fewer
    assert better["candidates"] <= first["candidates"] + 4


def test_lazy_look_ahead_pops_in_the_order_of_full_scores_and_drops_spent_neighbours(square, monkeypatch):
    """Nodes queued at their lower bound (`sequence_score`) come out in the order a queue scored in full
    when pushing would give, ties by queueing order; a neighbour of an attempt with no polishes left is
    dropped without its rollout."""
    rng = np.random.default_rng(3)
    steps, pushers = 3, len(square.pushers)

    class Attempt:
        scenario = square
        scores = rng.dirichlet(np.ones(pushers), size=steps)

    attempts = [Attempt(), Attempt()]
    sequences = [tuple(int(m) for m in rng.integers(0, pushers, steps)) for _ in range(40)]
    extra = {seq: float(rng.choice([0.0, 0.0, rng.uniform(0, 3)])) for seq in sequences}   # ties included
    rolled = []

    def look_ahead(self, attempt, sequence, source):
        rolled.append(sequence)
        return extra[sequence]

    monkeypatch.setattr(search._Search, "look_ahead", look_ahead)
    eager, lazy = search._Search(None, 12, 0), search._Search(None, 12, 0)
    for k, sequence in enumerate(sequences):
        attempt = attempts[k % 2]
        label = "neighbour" if k % 3 else "carried"
        for s in (eager, lazy):
            s.children_left[id(attempt)] = 1
        eager.push(eager.score(attempt, sequence, None), label, attempt, sequence)
        lazy.queue(label, attempt, sequence, None)
    rolled.clear()
    order_eager = []
    while eager.frontier:
        node = search.heapq.heappop(eager.frontier)
        order_eager.append((node.priority, node.sequence, node.label))
    order_lazy = []
    while (node := lazy.pop(reached=False)) is not None:
        order_lazy.append((node.priority, node.sequence, node.label))
    assert order_lazy == order_eager
    assert len(rolled) == len(sequences)
    # Spent neighbours: attempt 0 has no polishes left, so its neighbours are dropped unscored.
    lazy = search._Search(None, 12, 0)
    lazy.children_left = {id(attempts[0]): 0, id(attempts[1]): 5}
    for k, sequence in enumerate(sequences):
        lazy.queue("neighbour", attempts[k % 2], sequence, None)
    rolled.clear()
    popped = []
    while (node := lazy.pop(reached=False)) is not None:
        popped.append(node.attempt)
    assert popped and all(a is attempts[1] for a in popped)
    assert len(rolled) == len(popped) == len(sequences) // 2
    # With a reached plan (or switch polishes) they are not dropped: the caller decides.
    lazy.queue("neighbour", attempts[0], sequences[0], None)
    assert lazy.pop(reached=True) is not None
