"""TabularMDP: storage, the three conventions of the course, and one test per validation error."""

import dataclasses
import re

import numpy as np
import pytest

from rlcourse.dp import policy_evaluation_exact, value_iteration
from rlcourse.examples import random_mdp, russell_norvig_4x3, two_state
from rlcourse.mdp import TabularMDP, format_label

# A valid little MDP to break one field at a time: 2 states x 2 actions.
P_OK = np.array(
    [
        [[1.0, 0.0], [0.2, 0.8]],
        [[0.0, 1.0], [0.5, 0.5]],
    ]
)
R_OK = np.array([[0.0, 1.0], [2.0, 3.0]])
LABELS = dict(state_labels=[(1, 1), (1, 2)], action_labels=["up", "down"])


def make(**changes):
    kwargs = dict(P=P_OK, R=R_OK, gamma=0.9, **LABELS)
    kwargs.update(changes)
    return TabularMDP(**kwargs)


# ----------------------------------------------------------------------
# Storage
# ----------------------------------------------------------------------


def test_fields_are_validated_read_only_float64_copies():
    P = P_OK.copy()
    mdp = make(P=P)
    P[0, 0, 0] = 123.0  # the caller's array is not shared
    assert mdp.P[0, 0, 0] == 1.0
    assert mdp.P.dtype == np.float64 and mdp.R.dtype == np.float64
    for name in ("P", "R", "terminal", "P_cont"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(mdp, name)[0] = 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        mdp.gamma = 0.5


def test_defaults_and_sizes():
    mdp = TabularMDP(P_OK, R_OK, 0.9)
    assert (mdp.n_states, mdp.n_actions) == (2, 2)
    assert mdp.state_labels == (0, 1) and mdp.action_labels == (0, 1)
    assert mdp.terminal.dtype == bool and not mdp.terminal.any()
    assert repr(mdp) == "TabularMDP(n_states=2, n_actions=2, gamma=0.9, n_terminal=0)"


def test_lists_and_numpy_labels_are_accepted():
    mdp = TabularMDP(P_OK.tolist(), R_OK.tolist(), 1, state_labels=np.array([[1, 1], [1, 2]]))
    assert mdp.state_labels == ((1, 1), (1, 2))
    assert mdp.gamma == 1.0 and isinstance(mdp.gamma, float)
    assert mdp.state_index((1, 2)) == 1
    with pytest.raises(KeyError, match=r"\(9,9\)"):
        mdp.state_index((9, 9))


def test_continuation_zeroes_exactly_the_terminal_rows():
    mdp = make(terminal=[False, True])
    np.testing.assert_array_equal(mdp.P_cont[0], P_OK[0])
    np.testing.assert_array_equal(mdp.P_cont[1], 0.0)
    np.testing.assert_array_equal(mdp.P, P_OK)  # P itself is kept as given


def test_replace_revalidates():
    mdp = dataclasses.replace(make(), gamma=0.5)
    assert mdp.gamma == 0.5
    with pytest.raises(ValueError, match="gamma"):
        dataclasses.replace(mdp, gamma=2.0)


def test_format_label():
    assert format_label((1, 2)) == "(1,2)"
    assert format_label("up") == "'up'"
    assert format_label(np.int64(3)) == "3"


# ----------------------------------------------------------------------
# Terminal convention (Russell & Norvig): value = max_a R[s, a], nothing after
# ----------------------------------------------------------------------


def test_terminal_value_is_its_best_reward_and_nothing_follows():
    # From state 0 every action leads to the terminal state 1, which would
    # pay 3 per step for ever if it were not terminal.
    P = np.zeros((2, 2, 2))
    P[:, :, 1] = 1.0
    R = np.array([[0.0, 0.0], [2.0, 3.0]])
    mdp = TabularMDP(P, R, gamma=0.5, terminal=[False, True])
    v = value_iteration(mdp).v
    np.testing.assert_allclose(v, [0.5 * 3.0, 3.0])
    # Evaluating a policy uses the action it takes in the terminal state.
    np.testing.assert_allclose(policy_evaluation_exact(mdp, [0, 0]), [1.0, 2.0])


def test_4x3_terminal_utilities_are_plus_and_minus_one():
    mdp = russell_norvig_4x3()
    v = value_iteration(mdp).v
    assert v[mdp.state_index((4, 3))] == 1.0
    assert v[mdp.state_index((4, 2))] == -1.0


# ----------------------------------------------------------------------
# The other conventions: state rewards R(s) and costs g(x, u)
# ----------------------------------------------------------------------


def test_from_state_rewards_repeats_the_reward_over_actions():
    mdp = TabularMDP.from_state_rewards(P_OK, [-1.0, 5.0], 0.9, terminal=[False, True], **LABELS)
    np.testing.assert_array_equal(mdp.R, [[-1.0, -1.0], [5.0, 5.0]])
    assert mdp.terminal.tolist() == [False, True]
    assert mdp.action_labels == ("up", "down")


def test_from_state_rewards_checks_the_shape():
    with pytest.raises(ValueError, match=r"r_s must have shape \(S,\)"):
        TabularMDP.from_state_rewards(P_OK, [1.0, 2.0, 3.0], 0.9)


@pytest.mark.parametrize("alpha", [0.0, 0.5, 0.95])
def test_costs_give_v_equal_to_minus_J(alpha):
    """Minimising g with discount alpha is maximising -g with gamma = alpha."""
    rng = np.random.default_rng(7)
    base = random_mdp(6, 3, rng)
    g = rng.uniform(0.0, 2.0, size=(6, 3))
    mdp = TabularMDP.from_costs(base.P, g, alpha)
    assert mdp.gamma == alpha
    np.testing.assert_array_equal(mdp.R, -g)

    # The lecture's value iteration, written in cost form: J = min_u g + alpha P J.
    J = np.zeros(6)
    for _ in range(2000):
        J = np.min(g + alpha * base.P @ J, axis=1)
    result = value_iteration(mdp, tol=1e-12)
    np.testing.assert_allclose(result.v, -J, atol=1e-9)
    np.testing.assert_array_equal(result.policy, np.argmin(g + alpha * base.P @ J, axis=1))


def test_costs_with_terminal_state():
    P = np.zeros((2, 2, 2))
    P[:, :, 1] = 1.0
    g = np.array([[1.0, 4.0], [2.0, 3.0]])
    mdp = TabularMDP.from_costs(P, g, alpha=1.0, terminal=[False, True])
    J = -value_iteration(mdp).v
    np.testing.assert_allclose(J, [1.0 + 2.0, 2.0])  # terminal costs min_u g = 2


def test_costs_take_the_discount_by_name():
    """discount= and the lecture's alpha= are the same argument; the MDP is the same either way."""
    rng = np.random.default_rng(3)
    base = random_mdp(4, 2, rng)
    g = rng.uniform(0.0, 1.0, size=(4, 2))
    by_name = TabularMDP.from_costs(base.P, g, discount=0.8)
    by_letter = TabularMDP.from_costs(base.P, g, alpha=0.8)
    assert by_name.gamma == by_letter.gamma == 0.8
    np.testing.assert_array_equal(by_name.R, by_letter.R)
    np.testing.assert_allclose(
        value_iteration(by_name, tol=1e-12).v, value_iteration(by_letter, tol=1e-12).v, rtol=0, atol=0
    )
    assert TabularMDP.from_costs(base.P, g, alpha=0.8, discount=0.8).gamma == 0.8  # the same value twice is fine


def test_costs_need_exactly_one_discount():
    P, g = np.ones((1, 1, 1)), np.ones((1, 1))
    with pytest.raises(TypeError, match=r"needs the discount: discount="):
        TabularMDP.from_costs(P, g)
    with pytest.raises(ValueError, match=r"two discounts, alpha=0.9 and discount=0.5"):
        TabularMDP.from_costs(P, g, alpha=0.9, discount=0.5)


# ----------------------------------------------------------------------
# One test per validation error; each message names the culprit
# ----------------------------------------------------------------------


def test_P_must_be_three_dimensional():
    with pytest.raises(
        ValueError, match=re.escape("P must be a 3-D array P[s, a, s'] of shape (S, A, S); got shape (2, 2)")
    ):
        make(P=np.eye(2))


def test_P_last_axis_must_match_the_states():
    with pytest.raises(ValueError, match=re.escape("last axis (next state s') must have S = 2 entries")):
        make(P=np.full((2, 2, 3), 1 / 3))


def test_P_must_have_states_and_actions():
    with pytest.raises(ValueError, match="at least one state and one action"):
        TabularMDP(np.zeros((0, 0, 0)), np.zeros((0, 0)), 0.9)


def test_P_must_be_numeric():
    with pytest.raises(ValueError, match="P must be a numeric array"):
        make(P=[[["a", "b"]]])


def test_R_shape_must_match_P():
    with pytest.raises(ValueError, match=re.escape("R must have shape (S, A) = (2, 2) to match P; got shape (2,)")):
        make(R=[1.0, 2.0])


def test_terminal_shape():
    with pytest.raises(
        ValueError, match=re.escape("terminal must be a boolean mask of shape (S,) = (2,); got shape (3,)")
    ):
        make(terminal=[True, False, False])


def test_terminal_must_be_boolean():
    with pytest.raises(ValueError, match="terminal must be a boolean mask.*dtype int"):
        make(terminal=[0, 1])


def test_state_labels_length():
    with pytest.raises(ValueError, match="state_labels has 3 entries, but there are 2 states"):
        make(state_labels=["a", "b", "c"])


def test_action_labels_length():
    with pytest.raises(ValueError, match="action_labels has 1 entries, but there are 2 actions"):
        make(action_labels=["up"])


def test_labels_must_be_unique():
    with pytest.raises(ValueError, match=re.escape("state_labels contains (1,1) more than once")):
        make(state_labels=[(1, 1), (1, 1)])


def test_labels_must_be_hashable():
    with pytest.raises(ValueError, match="action_labels must be hashable"):
        make(action_labels=[["up"], ["down"]])


def test_negative_probability_names_s_a_and_next_state():
    P = P_OK.copy()
    P[1, 1] = [1.25, -0.25]
    with pytest.raises(ValueError, match=re.escape("P[s=(1,2), a='down', s'=(1,2)] = -0.25 is negative")):
        make(P=P)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_probability_names_s_a_and_next_state(bad):
    P = P_OK.copy()
    P[0, 1, 0] = bad
    with pytest.raises(ValueError, match=re.escape(f"P[s=(1,1), a='down', s'=(1,1)] = {bad} is not finite")):
        make(P=P)


def test_row_not_summing_to_one_names_state_and_action():
    P = P_OK.copy()
    P[1, 0] = [0.0, 0.9]
    with pytest.raises(ValueError, match=re.escape("P[s=(1,2), a='up'] sums to 0.9, not 1 (tolerance 1e-08)")):
        make(P=P)


def test_row_sum_tolerance_is_1e_8():
    P = P_OK.copy()
    P[1, 0] = [0.0, 1.0 + 5e-9]
    make(P=P)  # within tolerance
    P[1, 0] = [0.0, 1.0 + 2e-8]
    with pytest.raises(ValueError, match=r"P\[s=\(1,2\), a='up'\] sums to 1.00000002"):
        make(P=P)


@pytest.mark.parametrize("bad", [np.nan, -np.inf])
def test_non_finite_reward_names_state_and_action(bad):
    R = R_OK.copy()
    R[1, 0] = bad
    with pytest.raises(ValueError, match=re.escape(f"R[s=(1,2), a='up'] = {bad} is not finite")):
        make(R=R)


@pytest.mark.parametrize("gamma", [-0.1, 1.0000001, np.nan, np.inf])
def test_gamma_outside_unit_interval(gamma):
    with pytest.raises(ValueError, match=re.escape(f"gamma must be in [0, 1]; got {gamma!r}")):
        make(gamma=gamma)


def test_gamma_must_be_a_number():
    with pytest.raises(TypeError, match="gamma must be a number; got 'high'"):
        make(gamma="high")


def test_labels_default_to_indices_in_messages():
    P = P_OK.copy()
    P[1, 0] = [0.0, 0.5]
    with pytest.raises(ValueError, match=re.escape("P[s=1, a=0] sums to 0.5")):
        TabularMDP(P, R_OK, 0.9)


def test_two_state_is_valid_at_every_gamma():
    for gamma in (0.0, 0.5, 1.0):
        assert two_state(gamma).gamma == gamma
