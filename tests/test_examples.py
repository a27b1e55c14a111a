"""The example factories: the 4x3 model cell by cell, the two-state MDP, random MDPs."""

import numpy as np
import pytest

from rlcourse._grid import RUSSELL_NORVIG_LAYOUT, RUSSELL_NORVIG_TERMINALS, grid_model
from rlcourse.examples import random_mdp, russell_norvig_4x3, two_state

UP, RIGHT, DOWN, LEFT = range(4)


def row(mdp, label, action):
    """P[label, action] as {next label: probability}."""
    return {mdp.state_labels[t]: round(p, 12) for t, p in enumerate(mdp.P[mdp.state_index(label), action]) if p > 0}


def test_4x3_states_actions_and_terminals():
    mdp = russell_norvig_4x3()
    assert mdp.state_labels == ((1, 1), (2, 1), (3, 1), (4, 1), (1, 2), (3, 2), (4, 2), (1, 3), (2, 3), (3, 3), (4, 3))
    assert mdp.action_labels == ("up", "right", "down", "left")
    assert [mdp.state_labels[s] for s in np.flatnonzero(mdp.terminal)] == [(4, 2), (4, 3)]
    assert mdp.gamma == 1.0
    r = {label: mdp.R[s, 0] for s, label in enumerate(mdp.state_labels)}
    assert r[(4, 3)] == 1.0 and r[(4, 2)] == -1.0 and r[(1, 1)] == -0.04
    assert (mdp.R == mdp.R[:, :1]).all()  # a state reward R(s)


def test_4x3_moves():
    mdp = russell_norvig_4x3()
    # 0.8 intended, 0.1 to each side; the left wall keeps the agent in place.
    assert row(mdp, (1, 1), UP) == {(1, 1): 0.1, (2, 1): 0.1, (1, 2): 0.8}
    # The blocked cell (2,2) keeps the agent in place too.
    assert row(mdp, (3, 2), LEFT) == {(3, 1): 0.1, (3, 2): 0.8, (3, 3): 0.1}
    assert row(mdp, (2, 1), UP) == {(1, 1): 0.1, (2, 1): 0.8, (3, 1): 0.1}
    # Corner: two walls.
    assert row(mdp, (1, 3), UP) == {(1, 3): 0.9, (2, 3): 0.1}
    # Terminal states loop.
    assert row(mdp, (4, 3), DOWN) == {(4, 3): 1.0}


def test_4x3_noise_and_reward_parameters():
    mdp = russell_norvig_4x3(reward=-0.5, gamma=0.9, noise=0.0)
    assert row(mdp, (1, 1), UP) == {(1, 2): 1.0}
    assert mdp.R[0, 0] == -0.5 and mdp.gamma == 0.9
    assert row(russell_norvig_4x3(noise=0.5), (1, 1), RIGHT) == {(1, 1): 0.25, (1, 2): 0.25, (2, 1): 0.5}


def test_grid_model_initial_distribution():
    model = grid_model(RUSSELL_NORVIG_LAYOUT, RUSSELL_NORVIG_TERMINALS, -0.04, 0.2)
    assert model.initial.tolist() == [1.0] + [0.0] * 10
    assert (model.width, model.height, model.blocked) == (4, 3, ((2, 2),))


def test_two_state_structure():
    mdp = two_state(0.8)
    assert mdp.state_labels == ("A", "B") and mdp.action_labels == ("stay", "move")
    assert mdp.R.tolist() == [[0.0, -1.0], [1.0, 0.0]]
    assert np.argmax(mdp.P, axis=2).tolist() == [[0, 1], [1, 0]]
    assert ((mdp.P == 0) | (mdp.P == 1)).all()


def test_random_mdp_is_reproducible_and_ignores_global_state():
    np.random.seed(0)  # noqa: NPY002 (the global state, which must not matter)
    a = random_mdp(6, 3, 42)
    np.random.seed(1)  # noqa: NPY002
    b = random_mdp(6, 3, np.random.default_rng(42))
    np.testing.assert_array_equal(a.P, b.P)
    np.testing.assert_array_equal(a.R, b.R)
    assert not np.array_equal(a.P, random_mdp(6, 3, 43).P)


def test_random_mdp_shapes_and_support():
    rng = np.random.default_rng(0)
    mdp = random_mdp(7, 2, rng, gamma=0.5, n_successors=3)
    assert (mdp.n_states, mdp.n_actions, mdp.gamma) == (7, 2, 0.5)
    assert ((mdp.P > 0).sum(axis=2) == 3).all()
    assert ((random_mdp(7, 2, rng).P > 0).sum(axis=2) == 7).all()
    # A shared generator moves on: two calls give different MDPs.
    assert not np.array_equal(random_mdp(3, 1, rng).R, random_mdp(3, 1, rng).R)


@pytest.mark.parametrize(
    "args,kwargs,error,message",
    [
        ((3, 2, None), {}, TypeError, "rng must be a numpy.random.Generator or a non-negative int seed .*; got None"),
        (
            (3, 2, np.random.RandomState(0)),
            {},
            TypeError,
            "rng must be a numpy.random.Generator or a non-negative int seed.*got RandomState",
        ),
        ((0, 2, 0), {}, ValueError, "need S >= 1 and A >= 1"),
        ((3, 0, 0), {}, ValueError, "need S >= 1 and A >= 1"),
        ((3, 2, 0), {"n_successors": 4}, ValueError, "n_successors must be between 1 and S = 3"),
        ((3, 2, 0), {"n_successors": 0}, ValueError, "n_successors must be between 1 and S = 3"),
    ],
)
def test_random_mdp_errors(args, kwargs, error, message):
    with pytest.raises(error, match=message):
        random_mdp(*args, **kwargs)
