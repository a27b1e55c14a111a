"""Dynamic programming, tested against closed forms, published tables,
the agreement of independent methods, and every error path."""

import re
import warnings

import numpy as np
import pytest

from rlcourse.dp import (
    ConvergenceWarning,
    bellman_backup,
    greedy_policy,
    improper_states,
    is_greedy,
    optimal_actions,
    policy_chain,
    policy_evaluation,
    policy_evaluation_exact,
    policy_evaluation_iterative,
    policy_iteration,
    proper_policy,
    value_iteration,
)
from rlcourse.examples import random_mdp, russell_norvig_4x3, two_state
from rlcourse.mdp import TabularMDP

UP, RIGHT, DOWN, LEFT = range(4)


def random_stochastic_policy(mdp, rng):
    return rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)


# ----------------------------------------------------------------------
# Closed form: the two-state MDP
# ----------------------------------------------------------------------


def two_state_solution(gamma):
    """v*(A) = max(0, (2 gamma - 1) / (1 - gamma)), v*(B) = 1 / (1 - gamma)."""
    v = np.array([max(0.0, (2 * gamma - 1) / (1 - gamma)), 1 / (1 - gamma)])
    policy = np.array([1 if gamma > 0.5 else 0, 0])  # A: move iff gamma > 1/2; B: stay
    return v, policy


@pytest.mark.parametrize("gamma", [0.0, 0.1, 0.3, 0.7, 0.9, 0.99])
def test_two_state_closed_form(gamma):
    mdp = two_state(gamma)
    v_star, pi_star = two_state_solution(gamma)

    vi = value_iteration(mdp, tol=1e-9)
    assert vi.converged
    assert np.max(np.abs(vi.v - v_star)) <= 1e-9
    np.testing.assert_array_equal(vi.policy, pi_star)

    pi = policy_iteration(mdp)
    assert pi.converged
    np.testing.assert_allclose(pi.v, v_star, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(pi.policy, pi_star)

    np.testing.assert_allclose(policy_evaluation_exact(mdp, pi_star), v_star, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(policy_evaluation(mdp, pi_star, "iterative"), v_star, atol=1e-9)


def test_two_state_every_policy_in_closed_form():
    gamma = 0.8
    mdp = two_state(gamma)
    # stay/stay: (0, 1/(1-g)); move/stay: (-1 + g/(1-g), 1/(1-g));
    # stay/move: (0, 0); move/move: v = [-1 + g vB, g vA] -> vA = -1/(1-g^2).
    expected = {
        (0, 0): [0.0, 5.0],
        (1, 0): [-1 + gamma * 5.0, 5.0],
        (0, 1): [0.0, 0.0],
        (1, 1): [-1 / (1 - gamma**2), -gamma / (1 - gamma**2)],
    }
    for policy, v in expected.items():
        np.testing.assert_allclose(policy_evaluation_exact(mdp, np.array(policy)), v, atol=1e-12)


def test_two_state_is_tied_at_gamma_one_half():
    q = policy_iteration(two_state(0.5)).q
    assert optimal_actions(q, atol=1e-12)[0].tolist() == [True, True]


# ----------------------------------------------------------------------
# Published table: Russell & Norvig's 4x3 world (figures 17.2 and 17.3)
# ----------------------------------------------------------------------

# Figure 17.3, gamma = 1, R(s) = -0.04; laid out as the figure's grid, rows 3, 2, 1 (so not formatted).
RN_UTILITIES = {
    (1, 3): 0.812, (2, 3): 0.868, (3, 3): 0.918, (4, 3): 1.0,
    (1, 2): 0.762, (3, 2): 0.660, (4, 2): -1.0,
    (1, 1): 0.705, (2, 1): 0.655, (3, 1): 0.611, (4, 1): 0.388,
}  # fmt: skip

# Figure 17.2(a): the optimal policy for R(s) = -0.04.  Note (3,1) goes
# left, the long way round, rather than up past the -1.  Laid out as the figure's grid.
RN_POLICY = {
    (1, 3): RIGHT, (2, 3): RIGHT, (3, 3): RIGHT,
    (1, 2): UP, (3, 2): UP,
    (1, 1): UP, (2, 1): LEFT, (3, 1): LEFT, (4, 1): LEFT,
}  # fmt: skip


def utilities_table(mdp, v):
    return {label: v[s] for s, label in enumerate(mdp.state_labels)}


@pytest.mark.parametrize("solver", ["value_iteration", "policy_iteration"])
def test_4x3_utilities_to_three_decimals(solver):
    mdp = russell_norvig_4x3()
    result = value_iteration(mdp) if solver == "value_iteration" else policy_iteration(mdp)
    assert result.converged
    got = utilities_table(mdp, result.v)
    for label, expected in RN_UTILITIES.items():
        assert got[label] == pytest.approx(expected, abs=5e-4), label


def test_4x3_optimal_policy_is_the_figure_and_unique():
    mdp = russell_norvig_4x3()
    q = policy_iteration(mdp).q
    mask = optimal_actions(q, atol=1e-9)
    figure = np.zeros(mdp.n_states, dtype=int)
    for label, action in RN_POLICY.items():
        figure[mdp.state_index(label)] = action
    assert is_greedy(figure, mask)
    # No ties in non-terminal states: the figure's policy is the only optimal one.
    assert (mask[~mdp.terminal].sum(axis=1) == 1).all()
    np.testing.assert_array_equal(value_iteration(mdp).policy[~mdp.terminal], figure[~mdp.terminal])


# Figure 17.2(b): how the living reward R(s) changes the optimal policy.
# Rows top to bottom, '#' the blocked cell, 'T' the exits.
RN_REGIMES = {
    -2.0: [">>>T", "^#>T", ">>>^"],  # R < -1.6284: leave as fast as possible, even by -1
    -0.2: [">>>T", "^#^T", "^>^<"],  # -0.4278 < R < -0.0850: shortest route, risking -1
    -0.04: [">>>T", "^#^T", "^<<<"],  # figure 17.2(a)
    -0.01: [">>>T", "^#<T", "^<<v"],  # -0.0221 < R < 0: no risk at all, bump into walls
}
ARROWS = {"^": UP, ">": RIGHT, "v": DOWN, "<": LEFT}


@pytest.mark.parametrize("reward", sorted(RN_REGIMES))
def test_4x3_living_reward_regimes(reward):
    mdp = russell_norvig_4x3(reward=reward)
    q = policy_iteration(mdp).q
    figure = np.zeros(mdp.n_states, dtype=int)
    for i, line in enumerate(RN_REGIMES[reward]):
        for col, char in enumerate(line, start=1):
            if char in ARROWS:
                figure[mdp.state_index((col, 3 - i))] = ARROWS[char]
    assert is_greedy(figure, q, atol=1e-9)
    assert (optimal_actions(q, atol=1e-9)[~mdp.terminal].sum(axis=1) == 1).all()


def test_4x3_discounted_utilities_satisfy_bellman_equation():
    mdp = russell_norvig_4x3(gamma=0.9)
    v = value_iteration(mdp, tol=1e-12).v
    # U(s) = R(s) + gamma max_a sum_s' P(s'|s,a) U(s') at every non-terminal state.
    rhs = -0.04 + 0.9 * np.max(mdp.P @ v, axis=1)
    np.testing.assert_allclose(v[~mdp.terminal], rhs[~mdp.terminal], atol=1e-11)


# ----------------------------------------------------------------------
# Agreement of independent methods
# ----------------------------------------------------------------------

RANDOM_CASES = [
    (seed, S, A, gamma, k)
    for seed, (S, A, gamma, k) in enumerate(
        [
            (S, A, gamma, k)
            for S, A in [(1, 1), (2, 3), (5, 2), (8, 4), (15, 3)]
            for gamma in (0.0, 0.5, 0.9, 0.99)
            for k in (None, 1)
        ]
    )
]


@pytest.mark.parametrize("seed,S,A,gamma,k", RANDOM_CASES)
def test_value_iteration_and_policy_iteration_agree(seed, S, A, gamma, k):
    mdp = random_mdp(S, A, seed, gamma=gamma, n_successors=k)
    vi = value_iteration(mdp, tol=1e-9)
    pi = policy_iteration(mdp)
    assert vi.converged and pi.converged
    assert np.max(np.abs(vi.v - pi.v)) <= 1e-9
    assert is_greedy(pi.policy, vi.q, atol=1e-8)
    assert is_greedy(vi.policy, pi.q, atol=1e-8)


def test_value_iteration_and_policy_iteration_agree_with_terminals_at_gamma_one():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(10):
        base = random_mdp(12, 3, rng, n_successors=3)
        terminal = np.zeros(12, dtype=bool)
        terminal[rng.choice(12, size=2, replace=False)] = True
        R = -np.abs(base.R)  # strictly negative rewards: improper policies cost -infinity
        R[R == 0] = -1.0
        mdp = TabularMDP(base.P, R, 1.0, terminal)
        try:
            proper_policy(mdp)
        except ValueError:
            continue  # some state cannot reach a terminal: not a shortest-path problem
        vi = value_iteration(mdp, tol=1e-12, max_iter=100_000)
        pi = policy_iteration(mdp)
        np.testing.assert_allclose(vi.v, pi.v, atol=1e-8)
        checked += 1
    assert checked >= 5


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("gamma", [0.3, 0.9, 0.99])
def test_exact_and_iterative_evaluation_agree(seed, gamma):
    rng = np.random.default_rng(seed)
    mdp = random_mdp(10, 3, rng, gamma=gamma, n_successors=4)
    deterministic = rng.integers(0, mdp.n_actions, size=mdp.n_states)
    stochastic = random_stochastic_policy(mdp, rng)
    for policy in (deterministic, stochastic):
        exact = policy_evaluation_exact(mdp, policy)
        iterative = policy_evaluation_iterative(mdp, policy, tol=1e-9)
        assert iterative.converged
        assert np.max(np.abs(iterative.v - exact)) <= 1e-9
        np.testing.assert_allclose(policy_evaluation(mdp, policy, method="iterative", tol=1e-9), exact, atol=1e-9)


def test_exact_and_iterative_evaluation_agree_at_gamma_one_on_4x3():
    mdp = russell_norvig_4x3()
    rng = np.random.default_rng(0)
    for policy in (proper_policy(mdp), random_stochastic_policy(mdp, rng)):
        exact = policy_evaluation_exact(mdp, policy)
        np.testing.assert_allclose(policy_evaluation_iterative(mdp, policy, tol=1e-13).v, exact, atol=1e-10)


def test_stochastic_one_hot_policy_equals_deterministic():
    mdp = random_mdp(6, 3, rng=11)
    policy = np.array([0, 2, 1, 1, 0, 2])
    one_hot = np.eye(3)[policy]
    np.testing.assert_allclose(policy_evaluation_exact(mdp, one_hot), policy_evaluation_exact(mdp, policy))


def test_stochastic_policy_is_the_average_of_its_chains():
    """Evaluating pi solves v = r_pi + gamma P_pi v with the mixed P_pi and r_pi."""
    mdp = random_mdp(5, 2, rng=4)
    pi = np.array([[0.25, 0.75]] * 5)
    P_pi, r_pi = policy_chain(mdp, pi)
    np.testing.assert_allclose(P_pi, 0.25 * mdp.P[:, 0] + 0.75 * mdp.P[:, 1])
    np.testing.assert_allclose(r_pi, 0.25 * mdp.R[:, 0] + 0.75 * mdp.R[:, 1])
    v = policy_evaluation_exact(mdp, pi)
    np.testing.assert_allclose(v, r_pi + mdp.gamma * P_pi @ v)


def test_policy_iteration_from_any_start_reaches_the_same_optimum():
    mdp = random_mdp(9, 4, rng=5, gamma=0.95)
    reference = policy_iteration(mdp)
    rng = np.random.default_rng(6)
    for _ in range(5):
        start = rng.integers(0, 4, size=9)
        result = policy_iteration(mdp, start)
        np.testing.assert_allclose(result.v, reference.v, atol=1e-10)


def test_policy_iteration_improves_monotonically():
    """The policy improvement theorem: every round's value is at least the last one's."""
    mdp = random_mdp(20, 4, rng=8, gamma=0.95)
    policy = np.zeros(20, dtype=int)
    previous = policy_evaluation_exact(mdp, policy)
    for _ in range(50):
        q = bellman_backup(mdp, previous)
        policy = greedy_policy(q)
        v = policy_evaluation_exact(mdp, policy)
        assert (v >= previous - 1e-10).all()
        if np.allclose(v, previous, atol=0, rtol=0):
            break
        previous = v
    np.testing.assert_allclose(v, policy_iteration(mdp).v, atol=1e-10)


# ----------------------------------------------------------------------
# Stopping rules are theorems
# ----------------------------------------------------------------------


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99])
@pytest.mark.parametrize("tol", [1e-1, 1e-3, 1e-6])
def test_value_iteration_tolerance_guarantee(gamma, tol):
    """Stopping at ||v_{k+1} - v_k|| <= tol (1 - gamma) / gamma gives ||v_{k+1} - v*|| <= tol."""
    for mdp in (random_mdp(12, 3, rng=int(gamma * 1000), gamma=gamma), russell_norvig_4x3(gamma=gamma)):
        v_star = policy_iteration(mdp).v  # exact: a linear solve for the optimal policy
        result = value_iteration(mdp, tol=tol)
        assert result.converged
        assert np.max(np.abs(result.v - v_star)) <= tol
        # ...and it stopped at the first sweep that met the rule.
        threshold = tol * (1 - gamma) / gamma
        assert result.history[-1] <= threshold
        assert (result.history[:-1] > threshold).all()
        assert result.iterations == result.history.size


def test_value_iteration_tolerance_guarantee_is_not_vacuous():
    """With a loose tolerance the error is a sizeable fraction of tol, so the check has teeth."""
    mdp = two_state(0.9)
    v_star, _ = two_state_solution(0.9)
    for tol in (1.0, 0.1, 0.01):
        error = np.max(np.abs(value_iteration(mdp, tol=tol).v - v_star))
        assert 0.05 * tol < error <= tol


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99])
def test_iterative_evaluation_tolerance_guarantee(gamma):
    mdp = random_mdp(10, 2, rng=1, gamma=gamma)
    policy = np.array([0, 1] * 5)
    exact = policy_evaluation_exact(mdp, policy)
    for tol in (1e-2, 1e-5):
        result = policy_evaluation_iterative(mdp, policy, tol=tol)
        assert result.converged
        assert np.max(np.abs(result.v - exact)) <= tol


def test_value_iteration_with_gamma_zero_is_one_greedy_step():
    mdp = random_mdp(4, 3, rng=2, gamma=0.0)
    result = value_iteration(mdp)
    assert result.iterations == 1 and result.converged
    np.testing.assert_array_equal(result.v, mdp.R.max(axis=1))


def test_value_iteration_result_is_consistent():
    mdp = russell_norvig_4x3(gamma=0.9)
    result = value_iteration(mdp)
    np.testing.assert_array_equal(result.v, result.q.max(axis=1))
    np.testing.assert_array_equal(result.policy, greedy_policy(result.q))
    assert result.history.shape == (result.iterations,)
    assert not result.v.flags.writeable and not result.history.flags.writeable


def test_value_iteration_from_a_given_start():
    mdp = two_state(0.9)
    v_star, _ = two_state_solution(0.9)
    result = value_iteration(mdp, v0=v_star)
    assert result.iterations == 1 and result.history[0] == pytest.approx(0, abs=1e-12)


def test_policy_iteration_history_counts_changed_states():
    mdp = russell_norvig_4x3()
    result = policy_iteration(mdp)
    assert result.history[-1] == 0 and (result.history[:-1] > 0).all()
    assert result.iterations == result.history.size
    # At gamma = 1 the default start is proper_policy; every state that ends
    # with a different action was changed at least once.
    start = proper_policy(mdp)
    np.testing.assert_array_equal(policy_iteration(mdp, start).history, result.history)
    assert np.count_nonzero(start != result.policy) <= result.history.sum()


def test_policy_iteration_does_not_cycle_among_tied_actions():
    """Two copies of every action: every policy is optimal, so nothing should change."""
    base = random_mdp(6, 2, rng=9)
    P = np.concatenate([base.P, base.P], axis=1)
    R = np.concatenate([base.R, base.R], axis=1)
    mdp = TabularMDP(P, R, 0.9)
    optimum = policy_iteration(base)
    start = optimum.policy + 2 * np.array([0, 1, 0, 1, 1, 0])  # the copies of the optimal actions
    result = policy_iteration(mdp, start)
    assert result.iterations == 1 and result.history.tolist() == [0]
    np.testing.assert_array_equal(result.policy, start)


# ----------------------------------------------------------------------
# gamma == 1: proper and improper policies
# ----------------------------------------------------------------------


def test_improper_policy_at_gamma_one_lists_the_states():
    mdp = russell_norvig_4x3(noise=0.0)
    right = np.full(mdp.n_states, RIGHT)
    assert [mdp.state_labels[s] for s in improper_states(mdp, right)] == [(1, 1), (2, 1), (3, 1), (4, 1), (1, 2)]
    message = re.escape(
        "with gamma = 1 the policy does not reach a terminal state with probability 1 from "
        "5 states (1,1), (2,1), (3,1), (4,1), (1,2)"
    )
    with pytest.raises(ValueError, match=message):
        policy_evaluation_exact(mdp, right)
    with pytest.raises(ValueError, match=message):
        policy_evaluation_iterative(mdp, right)
    with pytest.raises(ValueError, match=message):
        policy_evaluation(mdp, right, method="iterative")
    with pytest.raises(ValueError, match=message):
        policy_iteration(mdp, right)


def test_improper_stochastic_policy():
    mdp = russell_norvig_4x3(noise=0.0)
    pi = np.zeros((mdp.n_states, 4))
    for label, action in RN_POLICY.items():  # proper without noise
        pi[mdp.state_index(label), action] = 1.0
    pi[mdp.terminal, 0] = 1.0
    assert improper_states(mdp, pi).size == 0
    # Now (3,1) goes right and (4,1) tosses a coin between right (the wall)
    # and left: the pair never leaves the bottom row.
    pi[mdp.state_index((3, 1))] = [0.0, 1.0, 0.0, 0.0]
    pi[mdp.state_index((4, 1))] = [0.0, 0.5, 0.0, 0.5]
    with pytest.raises(ValueError, match=re.escape("from 2 states (3,1), (4,1);")):
        policy_evaluation_exact(mdp, pi)


def test_without_terminal_states_every_state_is_improper_at_gamma_one():
    with pytest.raises(ValueError, match=re.escape("from 2 states 'A', 'B';")):
        policy_evaluation_exact(two_state(1.0), [0, 0])


def test_the_same_policy_is_fine_with_discounting():
    mdp = russell_norvig_4x3(noise=0.0, gamma=0.9)
    v = policy_evaluation_exact(mdp, np.full(mdp.n_states, RIGHT))
    assert v[mdp.state_index((1, 2))] == pytest.approx(-0.04 / (1 - 0.9))  # bumps for ever


def test_long_lists_of_improper_states_are_shortened():
    mdp = random_mdp(40, 1, rng=0, gamma=1.0)
    with pytest.raises(ValueError, match="from 40 states 0, 1, .*, 24 and 15 more;"):
        policy_evaluation_exact(mdp, np.zeros(40, dtype=int))


def test_proper_policy_reaches_a_terminal_from_every_state():
    rng = np.random.default_rng(12)
    checked = 0
    for _ in range(20):
        base = random_mdp(15, 3, rng, gamma=1.0, n_successors=2)
        terminal = rng.random(15) < 0.15
        terminal[0] = True
        mdp = TabularMDP(base.P, base.R, 1.0, terminal)
        try:
            policy = proper_policy(mdp)
        except ValueError:
            continue
        assert improper_states(mdp, policy).size == 0
        policy_evaluation_exact(mdp, policy)  # does not raise
        checked += 1
    assert checked >= 10


def test_proper_policy_lists_states_that_cannot_reach_a_terminal():
    # 'a' leads to the exit; 'trap' only loops on itself.
    P = np.zeros((3, 1, 3))
    P[0, 0, 1] = 1.0
    P[1, 0, 1] = 1.0
    P[2, 0, 2] = 1.0
    mdp = TabularMDP(P, np.zeros((3, 1)), 1.0, [False, True, False], state_labels=["a", "exit", "trap"])
    with pytest.raises(ValueError, match=re.escape("no policy reaches a terminal state from state 'trap'")):
        proper_policy(mdp)
    with pytest.raises(ValueError, match=re.escape("no policy reaches a terminal state from state 'trap'")):
        policy_iteration(mdp)


def test_policy_iteration_at_gamma_one_starts_from_a_proper_policy():
    mdp = russell_norvig_4x3()
    assert improper_states(mdp, proper_policy(mdp)).size == 0
    assert policy_iteration(mdp).converged


# ----------------------------------------------------------------------
# Non-convergence: converged=False and a warning
# ----------------------------------------------------------------------


def test_value_iteration_that_cannot_converge_warns():
    """gamma = 1 and no terminal state: B earns 1 per step for ever, v grows without bound."""
    with pytest.warns(ConvergenceWarning, match=r"value_iteration did not converge in max_iter=50"):
        result = value_iteration(two_state(1.0), max_iter=50)
    assert not result.converged
    assert result.iterations == 50
    np.testing.assert_allclose(result.history, 1.0)
    assert result.v[1] == 50.0


def test_value_iteration_stopped_early_warns():
    with pytest.warns(ConvergenceWarning):
        result = value_iteration(russell_norvig_4x3(gamma=0.99), max_iter=3)
    assert not result.converged and result.iterations == 3


def test_iterative_evaluation_stopped_early_warns():
    mdp = two_state(0.999)
    with pytest.warns(ConvergenceWarning, match="policy_evaluation_iterative did not converge"):
        result = policy_evaluation_iterative(mdp, [1, 0], max_iter=10)
    assert not result.converged and result.iterations == 10 and result.history.shape == (10,)


def test_policy_iteration_stopped_early_warns_and_stays_consistent():
    mdp = russell_norvig_4x3()
    with pytest.warns(ConvergenceWarning, match="policy_iteration did not converge"):
        result = policy_iteration(mdp, max_iter=2)
    assert not result.converged and result.iterations == 2
    np.testing.assert_allclose(result.v, policy_evaluation_exact(mdp, result.policy))


def test_converged_runs_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        value_iteration(russell_norvig_4x3())
        policy_iteration(russell_norvig_4x3())
        policy_evaluation_iterative(two_state(), [1, 0])


# ----------------------------------------------------------------------
# Greedy policies and tie-aware comparisons
# ----------------------------------------------------------------------


def test_greedy_policy_breaks_ties_towards_the_lowest_index():
    q = np.array([[1.0, 1.0, 0.0], [0.0, 2.0, 2.0], [5.0, 5.0, 5.0]])
    np.testing.assert_array_equal(greedy_policy(q), [0, 1, 0])


def test_greedy_policy_treats_rounding_level_differences_as_ties():
    # 0.1 + 0.2 rounds to 0.30000000000000004: equal to 0.3 in exact arithmetic, so a tie
    assert greedy_policy([[0.3, 0.1 + 0.2]]).tolist() == [0]
    assert greedy_policy([[0.3, 0.1 + 0.2]], rtol=0).tolist() == [1]
    # the tolerance scales with the values: 1e-9 apart at 1e6 is rounding, 1e-12 apart at 1 is not
    assert greedy_policy([[1e6, 1e6 + 1e-9, 0.0]]).tolist() == [0]
    assert greedy_policy([[1.0, 1.0 + 1e-12, 0.0]]).tolist() == [1]
    # an infinite entry does not make every action a tie
    assert greedy_policy([[0.1, -np.inf, 0.2], [-np.inf, 5.0, 5.0 + 1e-3]]).tolist() == [2, 2]


def test_greedy_policy_is_the_same_for_a_product_in_any_summation_order():
    # Two actions with identical transition rows and rewards: their values are equal in exact
    # arithmetic, but the dot products are summed in different orders here (as two CPUs would).
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(50))
    v = rng.normal(size=50)
    forward, backward = float(np.sum(p * v)), float(np.sum((p * v)[::-1]))
    assert forward < backward  # the two orders round differently
    q = np.array([[forward, backward, forward - 1.0], [backward, forward, forward - 1.0]])
    assert greedy_policy(q).tolist() == [0, 0]


@pytest.mark.parametrize("rtol", [-1e-12, 1.0, "tiny", None])
def test_greedy_policy_rejects_a_bad_tolerance(rtol):
    with pytest.raises(ValueError, match="rtol must be a number in"):
        greedy_policy([[1.0, 2.0]], rtol=rtol)


def test_optimal_actions_tolerance():
    q = np.array([[1.0, 1.0 - 1e-9, 0.5]])
    assert optimal_actions(q).tolist() == [[True, True, False]]
    assert optimal_actions(q, atol=1e-12).tolist() == [[True, False, False]]


def test_is_greedy():
    q = np.array([[1.0, 1.0, 0.0], [0.0, 2.0, 1.0]])
    assert is_greedy([1, 1], q) and is_greedy([0, 1], q)
    assert not is_greedy([2, 1], q)
    assert is_greedy([[0.5, 0.5, 0.0], [0.0, 1.0, 0.0]], q)
    assert not is_greedy([[0.5, 0.0, 0.5], [0.0, 1.0, 0.0]], q)
    assert is_greedy([0, 1], optimal_actions(q))


def test_bellman_backup_terminal_rows_and_shape():
    mdp = russell_norvig_4x3()
    q = bellman_backup(mdp, np.full(mdp.n_states, 100.0))
    assert q.shape == (11, 4)
    np.testing.assert_array_equal(q[mdp.terminal], mdp.R[mdp.terminal])
    np.testing.assert_allclose(q[~mdp.terminal], -0.04 + 100.0)


def test_policy_chain_rows_of_terminal_states_are_zero():
    mdp = russell_norvig_4x3()
    P_pi, r_pi = policy_chain(mdp, np.zeros(mdp.n_states, dtype=int))
    np.testing.assert_array_equal(P_pi[mdp.terminal], 0.0)
    np.testing.assert_allclose(P_pi[~mdp.terminal].sum(axis=1), 1.0)
    np.testing.assert_array_equal(r_pi, mdp.R[:, 0])


# ----------------------------------------------------------------------
# Input validation: one test per error
# ----------------------------------------------------------------------

MDP = russell_norvig_4x3(gamma=0.9)


def test_deterministic_policy_wrong_shape():
    with pytest.raises(
        ValueError, match=re.escape("a deterministic policy must have shape (S,) = (11,); got shape (3,)")
    ):
        policy_evaluation_exact(MDP, np.zeros(3, dtype=int))


def test_deterministic_policy_must_be_integers():
    with pytest.raises(ValueError, match="must hold integer action indices; got dtype float64"):
        policy_evaluation_exact(MDP, np.zeros(11))


def test_deterministic_policy_action_out_of_range_names_the_state():
    policy = np.zeros(11, dtype=int)
    policy[MDP.state_index((3, 2))] = 4
    with pytest.raises(ValueError, match=re.escape("policy[s=(3,2)] = 4 is not an action index in 0..3")):
        policy_evaluation_exact(MDP, policy)
    policy[MDP.state_index((3, 2))] = -1
    with pytest.raises(ValueError, match=re.escape("policy[s=(3,2)] = -1 is not an action index")):
        policy_iteration(MDP, policy)


def test_stochastic_policy_wrong_shape():
    with pytest.raises(
        ValueError, match=re.escape("a stochastic policy must have shape (S, A) = (11, 4); got shape (11, 3)")
    ):
        policy_evaluation_exact(MDP, np.full((11, 3), 1 / 3))


def test_stochastic_policy_negative_names_the_state():
    pi = np.full((11, 4), 0.25)
    pi[MDP.state_index((1, 3))] = [0.5, 0.75, -0.25, 0.0]
    with pytest.raises(ValueError, match=re.escape("policy[s=(1,3), a=2] = -0.25 is not a probability")):
        policy_evaluation_exact(MDP, pi)


def test_stochastic_policy_not_finite_names_the_state():
    pi = np.full((11, 4), 0.25)
    pi[0, 1] = np.nan
    with pytest.raises(ValueError, match=re.escape("policy[s=(1,1), a=1] = nan is not a probability")):
        policy_evaluation_iterative(MDP, pi)


def test_stochastic_policy_rows_must_sum_to_one():
    pi = np.full((11, 4), 0.25)
    pi[MDP.state_index((2, 3))] = [0.25, 0.25, 0.25, 0.2]
    with pytest.raises(ValueError, match=re.escape("policy[s=(2,3)] sums to 0.95, not 1 (tolerance 1e-08)")):
        policy_evaluation(MDP, pi)


def test_policy_must_be_one_or_two_dimensional():
    with pytest.raises(ValueError, match=re.escape("a policy must have shape (S,) (action indices) or (S, A)")):
        policy_evaluation_exact(MDP, np.zeros((11, 4, 1)))


def test_policy_iteration_needs_a_deterministic_policy():
    with pytest.raises(ValueError, match="policy_iteration needs a deterministic policy"):
        policy_iteration(MDP, np.full((11, 4), 0.25))


def test_unknown_evaluation_method():
    with pytest.raises(ValueError, match="method must be 'exact' or 'iterative'; got 'monte carlo'"):
        policy_evaluation(MDP, np.zeros(11, dtype=int), method="monte carlo")


def test_values_wrong_shape():
    with pytest.raises(ValueError, match=re.escape("v must have shape (S,) = (11,); got shape (4,)")):
        bellman_backup(MDP, np.zeros(4))
    with pytest.raises(ValueError, match=re.escape("v0 must have shape (S,) = (11,)")):
        value_iteration(MDP, v0=np.zeros(3))
    with pytest.raises(ValueError, match=re.escape("v0 must have shape (S,) = (11,)")):
        policy_evaluation_iterative(MDP, np.zeros(11, dtype=int), v0=np.zeros(3))


def test_q_wrong_shape():
    with pytest.raises(ValueError, match=re.escape("q must have shape (S, A); got shape (3,)")):
        greedy_policy(np.zeros(3))
    with pytest.raises(ValueError, match=re.escape("q must have shape (S, A)")):
        optimal_actions(np.zeros((2, 0)))


@pytest.mark.parametrize("tol", [0.0, -1e-3, np.nan, np.inf])
def test_tolerance_must_be_positive(tol):
    with pytest.raises(ValueError, match=f"tol must be a finite number > 0; got {tol!r}"):
        value_iteration(MDP, tol=tol)
    with pytest.raises(ValueError, match=f"tol must be a finite number > 0; got {tol!r}"):
        policy_evaluation_iterative(MDP, np.zeros(11, dtype=int), tol=tol)


@pytest.mark.parametrize("max_iter,error", [(0, ValueError), (-5, ValueError), (2.5, ValueError)])
def test_max_iter_must_be_a_positive_integer(max_iter, error):
    with pytest.raises(error, match=f"max_iter must be an integer >= 1; got {max_iter!r}"):
        value_iteration(MDP, max_iter=max_iter)
    with pytest.raises(error, match=f"max_iter must be an integer >= 1; got {max_iter!r}"):
        policy_iteration(MDP, max_iter=max_iter)
