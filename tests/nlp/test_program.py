"""The relaxed program: time convention, objective signs (docs/mechanics.md), its blocks."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake import symbolic as sym
from pydrake.solvers import SnoptSolver

from drake_prepush import mechanics, nlp
from drake_prepush.nlp import blocks
from drake_prepush.scenario import load_scenario


def test_time_step_is_total_time_over_segments(square):
    # delta = T / N (not [P]'s T / (N - 1)): N segments last exactly T (docs/mechanics.md).
    program = nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=4, horizon_s=2.0))
    assert program.delta * program.num_steps == pytest.approx(2.0)
    assert program.delta == pytest.approx(0.5)
    free = nlp.build_program(square, options=nlp.Options(variables="xi-p-P-T", num_steps=4))
    assert isinstance(free.T, sym.Variable)
    env = {free.T: 1.2}
    assert (free.delta * 4).Evaluate(env) == pytest.approx(1.2)


def test_dynamics_constraints_match_forward_euler(square):
    # A point built by P_{n+1} = P_n + (T/N) sum_m p xi satisfies every dynamics equality; a
    # point built with T/(N-1) does not.
    N = 3
    program = nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=N, horizon_s=1.5,
                                                            twist_variables=True))
    prog = program.prog
    rng = np.random.default_rng(1)
    x = np.zeros(prog.num_vars())
    xi = rng.uniform(-0.01, 0.01, program.xi.shape)
    p = rng.dirichlet(np.ones(4), size=N)

    def residual(delta):
        states = [np.array(square.problem.start)]
        for n in range(N):
            states.append(states[-1] + delta * np.einsum("k,kc->c", p[n], xi[n] / program.scale))
        values = x.copy()
        for variables, value in ((program.xi, xi), (program.p, p), (program.P[1:], np.array(states[1:])),
                                 (program.start, square.problem.start)):
            values[prog.FindDecisionVariableIndices(np.asarray(variables).reshape(-1))] = np.ravel(value)
        worst = 0.0
        for binding in prog.GetAllConstraints():
            vars_ = binding.variables()
            names = [v.get_name() for v in vars_]
            # The dynamics equalities are the constraints on P, p and xi alone (no cone forces).
            if not (any(n.startswith("P(") for n in names) and any(n.startswith("p(") for n in names)
                    and not any(n.startswith("lam(") for n in names)):
                continue
            value = binding.evaluator().Eval(values[prog.FindDecisionVariableIndices(vars_)])
            worst = max(worst, float(np.max(np.abs(value))))
        return worst

    assert residual(1.5 / N) < 1e-12
    assert residual(1.5 / (N - 1)) > 1e-4


def test_entropy_largest_at_uniform_zero_at_one_hot():
    uniform = np.full(4, 0.25)
    assert blocks.entropy(uniform) == pytest.approx(np.log(4))
    assert blocks.entropy(np.array([1 - 3e-12, 1e-12, 1e-12, 1e-12])) == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(0)
    for _ in range(50):
        assert blocks.entropy(rng.dirichlet(np.ones(4))) <= np.log(4) + 1e-12


def test_entropy_cost_decreases_as_p_concentrates(square, square_one_step):
    # The corrected sign (docs/mechanics.md): + lambda_e H(p), so the cost falls towards one-hot.
    program = square_one_step
    term = program.terms["entropy"]
    assert square.weights.lambda_e > 0
    values = []
    for c in (0.25, 0.5, 0.8, 0.95, 0.999):
        p = np.array([c] + [(1 - c) / 3] * 3)
        values.append(term.Evaluate({v: float(x) for v, x in zip(program.p[0], p)}))
    assert all(a > b for a, b in zip(values, values[1:]))
    assert values[0] == pytest.approx(square.weights.lambda_e * np.log(4))


def test_kl_nonnegative_zero_iff_equal():
    rng = np.random.default_rng(2)
    for _ in range(50):
        p, q = rng.dirichlet(np.ones(4)), rng.dirichlet(np.ones(4))
        assert blocks.kl_divergence(p, q) >= 0
        assert blocks.kl_divergence(p, p) == pytest.approx(0.0, abs=1e-15)
        if np.max(np.abs(p - q)) > 1e-3:
            assert blocks.kl_divergence(p, q) > 0


def test_entropy_and_kl_terms_evaluate_outside_the_probability_bounds(square_two_steps):
    # SNOPT can evaluate a probability below its bound (-0.14 was seen); the symbolic log must not raise
    # there, and within the bounds it is log itself, value and gradient.
    program = square_two_steps
    p = program.p
    inside = np.array([[0.7, 0.1, 0.1, 0.1], [0.25, 0.25, 0.3, 0.2]])
    outside = np.array([[1.136, -0.136, 0.0, 0.0], [0.25, 0.25, 0.3, 0.2]])
    for name, exact in (("entropy", lambda q: sum(blocks.entropy(row) for row in q)),
                        ("kl", lambda q: blocks.kl_divergence(q[1], q[0]))):
        term = program.terms[name]
        weight = term.Evaluate({v: float(x) for v, x in zip(p.reshape(-1), inside.reshape(-1))}) / exact(inside)
        assert weight > 0
        gradient = [term.Differentiate(v) for v in p.reshape(-1)]
        env = {v: float(x) for v, x in zip(p.reshape(-1), inside.reshape(-1))}
        step = 1e-7
        for k, v in enumerate(p.reshape(-1)):
            bumped = inside.reshape(-1).copy()
            bumped[k] += step
            numeric = (exact(bumped.reshape(inside.shape)) - exact(inside)) / step * weight
            assert gradient[k].Evaluate(env) == pytest.approx(numeric, rel=1e-4, abs=1e-5)
        value = term.Evaluate({v: float(x) for v, x in zip(p.reshape(-1), outside.reshape(-1))})
        assert np.isfinite(value)


def test_path_and_kl_enter_with_plus_signs(square, square_two_steps):
    # docs/mechanics.md: [R] subtracts both; here a longer path and a switch cost more.
    program = square_two_steps
    path, kl = program.terms["path"], program.terms["kl"]
    P = program.P
    short = {P[1][0]: 0.0, P[1][1]: 0.0, P[2][0]: 0.01, P[2][1]: 0.0}
    long = {P[1][0]: 0.03, P[1][1]: 0.0, P[2][0]: 0.01, P[2][1]: 0.0}
    for env in (short, long):
        env.update({P[0][0]: 0.0, P[0][1]: 0.0})
    assert path.Evaluate(long) > path.Evaluate(short) > 0
    same = {v: 0.25 for v in program.p.reshape(-1)}
    switch = dict(same)
    switch.update({program.p[1, 0]: 0.97, program.p[1, 1]: 0.01, program.p[1, 2]: 0.01, program.p[1, 3]: 0.01})
    assert kl.Evaluate(same) == pytest.approx(0.0, abs=1e-15)
    assert kl.Evaluate(switch) > 0


def test_goal_term_is_smoothed_distance(square, square_one_step):
    program = square_one_step
    goal = program.terms["goal"]
    env = {v: float(x) for v, x in zip(program.goal, [0.0, 0.0, 0.0])}
    env.update({v: float(x) for v, x in zip(program.P[1], [0.03, 0.04, 0.2])})
    exact = square.weights.goal_distance([0.03, 0.04, 0.2], [0, 0, 0])
    assert goal.Evaluate(env) == pytest.approx(exact, abs=2 * program.options.tolerances.goal_smoothing)


def test_integer_variant_has_binary_p_and_switch_count(square):
    program = nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=3, integer=True))
    assert len(program.prog.decision_variables()) > 0
    binaries = [v for v in program.p.reshape(-1) if v.get_type() == sym.Variable.Type.BINARY]
    assert len(binaries) == 3 * len(square.pushers)
    assert "entropy" not in program.terms and "kl" not in program.terms
    one_hot = {v: 0.0 for v in program.p.reshape(-1)}
    one_hot.update({program.p[0, 0]: 1.0, program.p[1, 0]: 1.0, program.p[2, 1]: 1.0})
    assert program.terms["switches"].Evaluate(one_hot) == pytest.approx(square.weights.lambda_kl * 1)


def test_fixed_pushers_keep_one_pusher_per_segment(square):
    program = nlp.build_program(square, options=nlp.Options(num_steps=2, pushers=(0, 3)))
    assert program.xi.shape == (2, 1, 3)
    assert program.pusher_ids.tolist() == [[0], [3]]
    assert "entropy" not in program.terms


def test_cover_relief_follows_the_start(t_shape):
    """Segment 0 may only use the cover pieces that hold the start (set_problem pins the reliefs)."""
    program = nlp.build_program(t_shape, options=nlp.Options(num_steps=2))
    box = program.relief_box.evaluator()
    program.set_problem([-0.035, 0.02, 0.0], t_shape.problem.goal)      # in the bar only
    np.testing.assert_array_equal(box.lower_bound(), [0.0, nlp.COVER_EXCLUDED])
    np.testing.assert_array_equal(box.upper_bound(), box.lower_bound())
    program.set_problem([0.02, 0.0, 0.0], t_shape.problem.goal)         # in the stem (and its run)
    np.testing.assert_array_equal(box.lower_bound(), [nlp.COVER_EXCLUDED, 0.0])
    assert nlp.build_program(load_scenario("square"), options=nlp.Options(num_steps=2)).relief_box is None


def test_a_region_piece_holds_every_state_in_that_cover_piece(t_shape):
    """Options.region_piece (a route leg's single-pusher tries): every state stays in the one cover piece,
    inside its half-planes by the containment margin, even towards a goal in the other piece, where the
    same polish without it leaves the piece."""
    from drake_prepush.nlp import plan_constant

    A, b = t_shape.pad_region.cover[0]                   # the T's bar
    start, goal = [-0.035, 0.02, 0.0], [0.03, 0.0, 0.0]   # in the bar only, in the stem only
    left = 0
    for m in range(len(t_shape.pushers)):
        held = plan_constant(t_shape, start, goal, steps=3, pusher=m, options=nlp.Options(region_piece=0))
        assert held is not None and not held["reached"]
        assert np.max(np.array(held["states"])[:, :2] @ A.T - b) <= -0.9 * nlp.Tolerances().containment_margin_m
        free = plan_constant(t_shape, start, goal, steps=3, pusher=m)
        left += np.max(np.array(free["states"])[:, :2] @ A.T - b) > 0
    assert left >= 1
    with pytest.raises(ValueError, match="region_piece = 2: expected the index of one of the 2 cover pieces"):
        nlp.build_program(t_shape, options=nlp.Options(num_steps=2, region_piece=2))
    for bad in (-1, True, 1.5):
        with pytest.raises(ValueError, match=f"region_piece = {bad!r}: expected None or a cover piece index"):
            nlp.Options(region_piece=bad)


def test_set_problem_updates_start_and_goal_without_rebuilding(square, square_two_steps):
    program = square_two_steps
    program.set_problem([0.01, 0.0, 0.1], [-0.01, 0.02, 0.0])
    np.testing.assert_allclose(program.start_box.evaluator().lower_bound(), [0.01, 0.0, 0.1])
    np.testing.assert_allclose(program.goal_box.evaluator().upper_bound(), [-0.01, 0.02, 0.0])


def test_binary_region_variables_encode_the_pieces_exactly():
    # Eq. 8: with psi fixed to a piece, a point is feasible iff it lies in that piece (margin aside).
    t_shape = load_scenario("t_shape")
    program = nlp.build_program(t_shape, options=nlp.Options(variables="xi-p-P", num_steps=1, integer=True,
                                                             region="binary"))
    pieces = t_shape.pad_region.cover
    assert program.psi.shape == (1, len(pieces))
    prog = program.prog
    rng = np.random.default_rng(4)
    names = lambda b: [v.get_name() for v in b.variables()]
    big = [b for b in prog.GetAllConstraints()
           if any(n.startswith("psi(") for n in names(b)) and any(n.startswith("P(") for n in names(b))]
    assert len(big) == sum(len(b) for _, b in pieces)
    x0, z0, x1, z1 = t_shape.pad_region.bounds
    for _ in range(200):
        point = rng.uniform([x0, z0], [x1, z1])
        for l, (A, b) in enumerate(pieces):
            values = {program.P[1][0].get_name(): point[0], program.P[1][1].get_name(): point[1]}
            values.update({program.psi[0, j].get_name(): float(j == l) for j in range(len(pieces))})
            satisfied = all(np.all(binding.evaluator().Eval(np.array([values[v.get_name()]
                                                                      for v in binding.variables()]))
                                   <= binding.evaluator().upper_bound() + 1e-12) for binding in big)
            inside = bool(np.all(A @ point <= b - program.options.tolerances.containment_margin_m))
            assert satisfied == inside


def _margin_bindings(program):
    """The linear constraints on one pusher's 4 lam variables alone (the force-margin rows)."""
    found = []
    for binding in program.prog.linear_constraints():
        names = [v.get_name() for v in binding.variables()]
        if len(names) == 4 and all(n.startswith("lam(") for n in names):
            found.append(binding)
    return found


def test_force_margin_zero_is_the_papers_program(square, square_two_steps):
    # The default adds nothing: same constraints, same cache key as before the option existed.
    plain = square_two_steps
    zero = nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=2, force_margin=0.0))
    assert len(zero.prog.GetAllConstraints()) == len(plain.prog.GetAllConstraints())
    assert _margin_bindings(zero) == []
    assert nlp.program_key(square, nlp.Options(force_margin=0.0)) == nlp.program_key(square, nlp.Options())
    assert nlp.program_key(square, nlp.Options(force_margin=0.1)) != nlp.program_key(square, nlp.Options())


@pytest.mark.parametrize("pushers", [None, (0, 3)])
def test_force_margin_constrains_every_pushers_edge_forces(square, pushers):
    # lam_k >= f sum_j lam_j for each pusher slot of each segment: an edge force (one lam alone)
    # violates it, the uniform force satisfies it, and f is exactly the floor.
    # (The 4-edge form: with pushers=None the default is the pair form, tested below.)
    f, N = 0.15, 2
    program = nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=N, pushers=pushers,
                                                            force_margin=f, edge_pairs=False))
    bindings = _margin_bindings(program)
    K = program.pusher_ids.shape[1]
    assert len(bindings) == N * K
    covered = {tuple(sorted(v.get_name() for v in b.variables())) for b in bindings}
    assert covered == {tuple(sorted(v.get_name() for v in program.lam[n, k])) for n in range(N) for k in range(K)}

    def satisfied(binding, lam):
        evaluator = binding.evaluator()
        value = evaluator.Eval(np.asarray(lam, float))
        return bool(np.all(value >= evaluator.lower_bound() - 1e-12) and np.all(value <= evaluator.upper_bound()))

    for binding in bindings:
        assert not satisfied(binding, [1.0, 0.0, 0.0, 0.0])
        assert satisfied(binding, [0.5, 0.5, 0.5, 0.5])
        floor = [f, f, f, 1 - 3 * f]                        # sum 1, the smallest share exactly f
        assert satisfied(binding, floor)
        assert not satisfied(binding, [f - 1e-6, f, f, 1 - 3 * f + 1e-6])
        assert satisfied(binding, 7.0 * np.array(floor))    # homogeneous: the force's size is free


BUNDLED = ("square", "t_shape", "l_shape")


@pytest.mark.parametrize("name", BUNDLED)
def test_pair_generators_give_every_pushers_edge_wrench(name):
    # sum_k lam_k w_k = (PAIR_MAP lam) G for every pusher: the 4th direction of lam changes no wrench.
    scenario = load_scenario(name)
    rng = np.random.default_rng(5)
    for pusher in scenario.pushers:
        generators = mechanics.edge_pair_generators(pusher)
        assert generators is not None
        edges = mechanics.edge_wrenches(pusher)
        for lam in rng.uniform(0.0, 2.0, size=(20, 4)):
            np.testing.assert_allclose((mechanics.PAIR_MAP @ lam) @ generators, lam @ edges, atol=1e-12)
        flat = np.array([1.0, -1.0, -1.0, 1.0])             # moves tangential force between the ends
        np.testing.assert_allclose(mechanics.PAIR_MAP @ flat, 0.0, atol=1e-15)
        np.testing.assert_allclose(flat @ edges, 0.0, atol=1e-12)


def test_pair_generators_refuse_contacts_off_the_tangent_line(square):
    import dataclasses
    pusher = square.pushers[0]
    bent = dataclasses.replace(pusher, contacts=np.array(pusher.contacts) + np.array([[0.0, 0.0], [0.0, 0.0]])
                               + 0.01 * np.outer([0.0, 1.0], pusher.normal))
    assert mechanics.edge_pair_generators(bent) is None


def _lam_exists(c, f):
    """LP: is there lam >= 0 with PAIR_MAP lam = c and lam_k >= f sum lam?"""
    from scipy.optimize import linprog
    rows = -(np.eye(4) - f * np.ones((4, 4)))
    result = linprog(np.zeros(4), A_ub=rows, b_ub=np.zeros(4), A_eq=mechanics.PAIR_MAP, b_eq=c,
                     bounds=[(0, None)] * 4, method="highs")
    return result.status == 0


@pytest.mark.parametrize("f", [0.0, 0.1, 0.2])
def test_pair_cone_rows_are_exactly_the_image_of_the_edge_cone(square, f):
    # The program's linear rows on c hold iff some lam with lam_k >= f sum lam has those pair forces,
    # and the canonical split is such a lam.
    program = nlp.build_program(square, options=nlp.Options(variables="xi-p-P", num_steps=1, force_margin=f))
    assert program.lam is None and program.pairs.shape == (1, len(square.pushers), 3)
    names = {v.get_name() for v in program.pairs[0, 0]}
    rows = [b for b in program.prog.linear_constraints() if {v.get_name() for v in b.variables()} == names]
    assert len(rows) == 1

    def holds(c):
        evaluator = rows[0].evaluator()
        value = evaluator.Eval(np.asarray(c, float))
        return bool(np.all(value >= evaluator.lower_bound() - 1e-12) and np.all(value <= evaluator.upper_bound()))

    rng = np.random.default_rng(7)
    c12 = rng.uniform(0, 1, size=(400, 2))
    candidates = np.column_stack([c12, rng.uniform(-1.2, 1.2, 400) * c12.sum(axis=1)])
    inside = 0
    for c in candidates:
        # Keep clear of the boundary, where the LP and the rows differ only by rounding.
        total = c[0] + c[1]
        slack = min(c[0] - 2 * f * total, c[1] - 2 * f * total, (1 - 4 * f) * total - abs(c[2]))
        if abs(slack) < 1e-6:
            continue
        assert holds(c) == _lam_exists(c, f)
        if holds(c):
            inside += 1
            lam = mechanics.edge_pair_split(c, f)
            np.testing.assert_allclose(mechanics.PAIR_MAP @ lam, c, atol=1e-12)
            assert np.all(lam >= f * lam.sum() - 1e-12)
    assert 10 < inside < 390
    # Edge forces that meet the margin map into the rows.
    for lam in rng.uniform(0, 1, size=(50, 4)):
        lam = f * lam.sum() + (1 - 4 * f) * lam
        assert holds(mechanics.PAIR_MAP @ lam)


def _expression_values(program, values_by_name):
    """Values of every ExpressionConstraint and ExpressionCost of `program` at named variable values."""
    prog = program.prog
    x = np.array([values_by_name[v.get_name()] for v in prog.decision_variables()])
    constraints = [prog.EvalBinding(b, x) for b in prog.GetAllConstraints()
                   if type(b.evaluator()).__name__ == "ExpressionConstraint"]
    costs = [prog.EvalBinding(b, x) for b in prog.GetAllCosts()]
    return np.concatenate(constraints), np.concatenate(costs)


@pytest.mark.parametrize("name", ["square", "l_shape"])
def test_pairs_and_carried_speeds_are_the_four_edge_program_at_mapped_points(name):
    # Same limit-surface values, dynamics residuals and costs at random points, with c = PAIR_MAP lam
    # and w = p speed: the same twist set, the same program.
    scenario = load_scenario(name)
    N = 3
    old = nlp.build_program(scenario, options=nlp.Options(num_steps=N, edge_pairs=False, carried_steps=False))
    new = nlp.build_program(scenario, options=nlp.Options(num_steps=N))
    assert old.pairs is None and old.carried is None and new.lam is None
    K = new.pusher_ids.shape[1]
    rng = np.random.default_rng(11)
    for _ in range(5):
        lam = rng.uniform(0, 1.5, size=(N, K, 4))
        speed = rng.uniform(0, 0.06, size=(N, K))
        p = rng.dirichlet(np.ones(K), size=N)
        values = {}
        for v in old.prog.decision_variables():
            values[v.get_name()] = rng.uniform(-0.03, 0.03)
        for n in range(N):
            for k in range(K):
                values.update({v.get_name(): x for v, x in zip(old.lam[n, k], lam[n, k])})
                values.update({v.get_name(): x for v, x in zip(new.pairs[n, k], mechanics.PAIR_MAP @ lam[n, k])})
                values[old.speed[n, k].get_name()] = speed[n, k]
                values[new.carried[n, k].get_name()] = p[n, k] * speed[n, k]
                values[old.p[n, k].get_name()] = p[n, k]
        values[old.T.get_name()] = rng.uniform(0.5, 2.5)
        constraints_old, costs_old = _expression_values(old, values)
        constraints_new, costs_new = _expression_values(new, values)
        np.testing.assert_allclose(constraints_new, constraints_old, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(costs_new, costs_old, rtol=1e-12, atol=1e-15)


def test_relaxed_solution_reports_edge_forces_and_speeds(square):
    # Program.solution gives the 4 edge forces (canonical split) and speed = w / p, as before.
    program = nlp.build_program(square, options=nlp.Options(num_steps=2, force_margin=0.1))
    start, goal = np.array([0.01, 0.0, 0.0]), square.problem.goal
    program.set_problem(start, goal)
    nlp.initial_guess(program, start, goal)
    result = SnoptSolver().Solve(program.prog, program.prog.initial_guess(), None)
    solution = program.solution(result)
    pairs = result.GetSolution(program.pairs.reshape(-1)).reshape(program.pairs.shape)
    np.testing.assert_allclose(np.einsum("ce,nke->nkc", mechanics.PAIR_MAP, solution["lam"]), pairs, atol=1e-12)
    assert np.all(solution["lam"] >= 0.1 * solution["lam"].sum(axis=2, keepdims=True) - 1e-6)
    carried = result.GetSolution(program.carried.reshape(-1)).reshape(program.carried.shape)
    np.testing.assert_allclose(solution["speed"] * solution["p"], carried, rtol=1e-12)
    assert np.all(solution["speed"] <= 0.06 + 1e-6)


def test_variable_scaling_covers_states_and_speeds(square):
    # Solver scaling only (SetVariableScaling): states by half the pad region's extent, speeds by vmax.
    vmax = square.problem.speed_limit_mps   # Tolerances() leaves it to the scenario
    for options in (nlp.Options(num_steps=3), nlp.Options(num_steps=3, pushers=(0, 1, 2))):
        program = nlp.build_program(square, options=options)
        scaling = program.prog.GetVariableScaling()
        index = program.prog.FindDecisionVariableIndex
        for v in np.asarray(program.P[1:]).reshape(-1):
            assert scaling[index(v)] == pytest.approx(0.04)
        speeds = program.carried if program.carried is not None else program.speed
        for v in speeds.reshape(-1):
            assert scaling[index(v)] == pytest.approx(vmax)
        assert len(scaling) == program.P[1:].size + speeds.size
    plain = nlp.build_program(square, options=nlp.Options(num_steps=3, variable_scaling=False))
    assert plain.prog.GetVariableScaling() == {}
