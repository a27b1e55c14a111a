"""Sparse MDPs: the same answers as the dense form, vectorised validation
that names the state and action, modified policy iteration, and grid worlds
built directly in sparse form.  (The 10^6-state solve is in
benchmarks/solvers.py, not here.)"""

import dataclasses
import importlib.util
import os
import re
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse

from rlcourse import dp_large
from rlcourse._fast import compiled
from rlcourse._grid import grid_model
from rlcourse.dp import (
    ConvergenceWarning,
    bellman_backup,
    improper_states,
    is_greedy,
    modified_policy_iteration,
    policy_chain,
    policy_evaluation,
    policy_evaluation_exact,
    policy_iteration,
    proper_policy,
    value_iteration,
)
from rlcourse.examples import grid_world, random_mdp, russell_norvig_4x3, two_state
from rlcourse.mdp import TabularMDP

# ----------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------


def assert_same_solutions(dense, sparse, *, gamma_one_pi=True):
    """Every solver gives the same values (and tie-aware the same policies) in both forms."""
    assert not dense.is_sparse and sparse.is_sparse
    rng = np.random.default_rng(0)
    v = rng.standard_normal(dense.n_states)
    np.testing.assert_allclose(bellman_backup(sparse, v), bellman_backup(dense, v), rtol=1e-12, atol=1e-12)

    vi_d, vi_s = value_iteration(dense, tol=1e-9), value_iteration(sparse, tol=1e-9)
    assert vi_d.converged and vi_s.converged
    np.testing.assert_allclose(vi_s.v, vi_d.v, atol=1e-10)
    assert abs(vi_s.iterations - vi_d.iterations) <= 1
    assert is_greedy(vi_s.policy, vi_d.q, atol=1e-8) and is_greedy(vi_d.policy, vi_s.q, atol=1e-8)
    np.testing.assert_array_equal(vi_s.v, vi_s.q.max(axis=1))

    if dense.gamma < 1 or gamma_one_pi:
        pi_d, pi_s = policy_iteration(dense), policy_iteration(sparse)
        assert pi_d.converged and pi_s.converged
        np.testing.assert_allclose(pi_s.v, pi_d.v, atol=1e-10)
        assert is_greedy(pi_s.policy, pi_d.q, atol=1e-8)

    policy = vi_d.policy
    stochastic = rng.dirichlet(np.ones(dense.n_actions), size=dense.n_states)
    for pol in (policy, stochastic):
        if dense.gamma == 1 and improper_states(dense, pol).size:
            continue
        P_d, r_d = policy_chain(dense, pol)
        P_s, r_s = policy_chain(sparse, pol)
        np.testing.assert_allclose(P_s.toarray(), P_d, atol=1e-15)
        np.testing.assert_allclose(r_s, r_d, atol=1e-15)
        exact = policy_evaluation_exact(dense, pol)
        for solver in ("auto", "direct", "krylov") + (("iterative",) if dense.gamma < 1 else ()):
            np.testing.assert_allclose(policy_evaluation_exact(sparse, pol, solver=solver, tol=1e-10), exact, atol=1e-9)
        iterative = policy_evaluation(sparse, pol, "iterative", tol=1e-9)
        np.testing.assert_allclose(iterative, policy_evaluation(dense, pol, "iterative", tol=1e-9), atol=1e-12)
        if dense.gamma < 1:  # the tolerance is a guarantee only then
            assert np.max(np.abs(iterative - exact)) <= 1e-9


RANDOM_CASES = [
    (seed, S, A, gamma, k)
    for seed, (S, A, gamma, k) in enumerate(
        [
            (S, A, gamma, k)
            for S, A in [(1, 1), (2, 3), (6, 2), (12, 4), (30, 3)]
            for gamma in (0.0, 0.5, 0.9, 0.99)
            for k in (None, 1, 3)
            if k is None or k <= S
        ]
    )
]


# ----------------------------------------------------------------------
# Sparse and dense forms agree
# ----------------------------------------------------------------------


@pytest.mark.parametrize("seed,S,A,gamma,k", RANDOM_CASES)
def test_random_mdps_agree(seed, S, A, gamma, k):
    dense = random_mdp(S, A, seed, gamma=gamma, n_successors=k)
    sparse = random_mdp(S, A, seed, gamma=gamma, n_successors=k, sparse=True)
    np.testing.assert_array_equal(sparse.P.toarray().reshape(S, A, S), dense.P)
    np.testing.assert_array_equal(sparse.R, dense.R)
    assert_same_solutions(dense, sparse)


@pytest.mark.parametrize("seed", range(6))
def test_random_mdps_with_terminals_at_gamma_one_agree(seed):
    rng = np.random.default_rng(100 + seed)
    base = random_mdp(20, 3, rng, n_successors=3)
    terminal = np.zeros(20, dtype=bool)
    terminal[rng.choice(20, size=3, replace=False)] = True
    R = -np.abs(base.R) - 0.1  # strictly negative: improper policies cost -infinity
    dense = TabularMDP(base.P, R, 1.0, terminal)
    sparse = dense.to_sparse()
    try:
        start = proper_policy(dense)
    except ValueError:
        with pytest.raises(ValueError, match="no policy reaches a terminal state"):
            proper_policy(sparse)
        return
    np.testing.assert_array_equal(proper_policy(sparse), start)
    assert_same_solutions(dense, sparse)


@pytest.mark.parametrize("gamma", [0.5, 0.9, 1.0])
def test_4x3_agrees(gamma):
    dense = russell_norvig_4x3(gamma=gamma)
    assert_same_solutions(dense, dense.to_sparse())


@pytest.mark.parametrize("gamma", [0.0, 0.3, 0.9, 0.99])
def test_two_state_agrees(gamma):
    dense = two_state(gamma)
    assert_same_solutions(dense, dense.to_sparse())


@pytest.mark.parametrize("name,gamma", [("4x4", 0.9), ("8x8", 0.99), ("8x8", 1.0)])
def test_frozen_lake_agrees(name, gamma):
    dense = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", map_name=name), gamma=gamma)
    sparse = dense.to_sparse()
    # Zero-reward cycles make some policies improper and finite at gamma = 1: no PI there.
    assert_same_solutions(dense, sparse, gamma_one_pi=False)


def test_grid_world_forms_agree():
    dense = grid_world(7, 9, walls=[(3, 3), (4, 3), (5, 5)], noise=0.3, sparse=False)
    sparse = grid_world(7, 9, walls=[(3, 3), (4, 3), (5, 5)], noise=0.3)
    assert_same_solutions(dense, sparse)


def test_improper_states_agree_on_the_noiseless_4x3():
    dense = russell_norvig_4x3(noise=0.0)
    sparse = dense.to_sparse()
    for action in range(4):
        policy = np.full(dense.n_states, action)
        np.testing.assert_array_equal(improper_states(sparse, policy), improper_states(dense, policy))
    assert improper_states(sparse, np.full(11, 1)).tolist() == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(proper_policy(sparse), proper_policy(dense))


def test_improper_policy_at_gamma_one_is_refused_in_sparse_form():
    sparse = russell_norvig_4x3(noise=0.0).to_sparse()
    with pytest.raises(
        ValueError, match=re.escape("does not reach a terminal state with probability 1 from 5 states (1,1)")
    ):
        policy_evaluation_exact(sparse, np.full(11, 1))


def test_proper_policy_names_the_stuck_states_in_sparse_form():
    P = np.zeros((3, 1, 3))
    P[0, 0, 1] = P[1, 0, 1] = P[2, 0, 2] = 1.0
    mdp = TabularMDP(P, np.zeros((3, 1)), 1.0, [False, True, False], state_labels=["a", "exit", "trap"]).to_sparse()
    with pytest.raises(ValueError, match=re.escape("no policy reaches a terminal state from state 'trap'")):
        proper_policy(mdp)


def test_conversions_round_trip():
    dense = russell_norvig_4x3(gamma=0.9)
    sparse = dense.to_sparse()
    assert sparse.to_sparse() is sparse and dense.to_dense() is dense
    back = sparse.to_dense()
    np.testing.assert_array_equal(back.P, dense.P)
    np.testing.assert_array_equal(back.P_cont, dense.P_cont)
    assert back.state_labels == dense.state_labels and back.action_labels == dense.action_labels
    np.testing.assert_array_equal(sparse.terminal, dense.terminal)
    assert sparse.gamma == dense.gamma and repr(sparse) == repr(dense)


def test_to_dense_refuses_a_huge_array():
    big = grid_world(200, 200)
    with pytest.raises(ValueError, match="a dense P for 40000 states and 4 actions needs 47.7 GiB"):
        big.to_dense()


# ----------------------------------------------------------------------
# The sweeps of rlcourse.dp_large: compiled (numba) or blocked (scipy), the same bits as the
# plain loops of rlcourse.dp
# ----------------------------------------------------------------------

#: How value iteration sweeps a sparse MDP: "plain" (the loop of rlcourse.dp, around
#: bellman_backup), "compiled" (rlcourse._numba_sweeps; needs numba, the fast extra),
#: "blocked" (scipy products block by block; what rlcourse has without numba).
KINDS = ("plain", "compiled", "blocked")

# numba installed, and not switched off for this run (RLCOURSE_NUMBA=0: the numpy paths only)
HAS_NUMBA = importlib.util.find_spec("numba") is not None and os.environ.get("RLCOURSE_NUMBA", "1") != "0"
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="needs numba, the fast extra: pip install 'rlcourse[fast]'")


def kinds(*names):
    """``names`` as parameters, the compiled one skipped without numba."""
    return [pytest.param(k, marks=needs_numba) if k == "compiled" else k for k in names]


def use(patch, kind, block_bytes=700):
    """Make every sparse MDP's value iteration run the ``kind`` sweeps, whatever its size."""
    if kind == "plain":
        patch.setattr(dp_large, "handles", lambda mdp: False)
    elif kind == "blocked":
        patch.setattr(dp_large, "compiled_kernels", lambda: None)
        patch.setattr(dp_large, "BLOCK_BYTES", block_bytes)


def kind_of(sweeps):
    return "compiled" if sweeps.compiled is not None else "blocked"


@needs_numba
def test_the_compiled_sweep_is_the_one_sparse_mdps_get_with_numba():
    assert dp_large.compiled_kernels() is not None
    assert kind_of(dp_large._Sweeps(grid_world(40, 40))) == "compiled"
    assert kind_of(dp_large._Sweeps(grid_world(2, 1))) == "compiled"


def test_numba_can_be_switched_off_or_missing(monkeypatch):
    compiled.cache_clear()
    monkeypatch.setenv("RLCOURSE_NUMBA", "0")
    assert dp_large.compiled_kernels() is None
    compiled.cache_clear()
    monkeypatch.delenv("RLCOURSE_NUMBA")
    monkeypatch.setitem(sys.modules, "rlcourse._numba_sweeps", None)  # import fails: as without numba
    assert dp_large.compiled_kernels() is None
    assert kind_of(dp_large._Sweeps(grid_world(5, 5))) == "blocked"
    compiled.cache_clear()
    monkeypatch.delitem(sys.modules, "rlcourse._numba_sweeps")
    assert (dp_large.compiled_kernels() is not None) == (importlib.util.find_spec("numba") is not None)
    compiled.cache_clear()


def test_a_broken_kernel_module_is_an_error_not_a_missing_numba(monkeypatch, tmp_path):
    """Only a missing numba (or kernel module) means "no compiled kernels"; any other failed import is raised."""
    monkeypatch.delenv("RLCOURSE_NUMBA", raising=False)
    (tmp_path / "rlcourse_broken_kernels.py").write_text("import rlcourse_no_such_module_at_all\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    compiled.cache_clear()
    monkeypatch.setitem(sys.modules, "rlcourse._broken", None)  # a missing kernel module: None
    assert compiled("_broken") is None
    monkeypatch.delitem(sys.modules, "rlcourse._broken")
    compiled.cache_clear()
    real = importlib.import_module

    def importing(name, *args):
        return real("rlcourse_broken_kernels") if name == "rlcourse._broken" else real(name, *args)

    monkeypatch.setattr(importlib, "import_module", importing)
    with pytest.raises(ModuleNotFoundError, match="rlcourse_no_such_module_at_all"):
        compiled("_broken")
    compiled.cache_clear()


def test_every_sparse_mdp_is_handed_over_and_no_dense_one():
    assert dp_large.handles(grid_world(3, 3)) and not dp_large.handles(grid_world(3, 3).to_dense())


def large_cases():
    """Sparse MDPs with terminal states (empty rows), rows of 1 to 9 entries, one action, many actions."""
    walls = [(3, 3), (4, 3), (5, 5), (9, 2)]
    rng = np.random.default_rng(7)
    base = random_mdp(40, 5, rng, gamma=0.95, n_successors=3)
    terminal = np.zeros(40, dtype=bool)
    terminal[[0, 17, 39]] = True
    return [
        grid_world(11, 13, walls=walls, noise=0.3, gamma=0.97),
        grid_world(6, 7, noise=0.0, gamma=0.9),  # deterministic: one entry per row
        TabularMDP(base.P, base.R, 0.95, terminal).to_sparse(),
        random_mdp(23, 1, 8, gamma=0.9, n_successors=2, sparse=True),
        random_mdp(9, 7, 9, gamma=0.8, sparse=True),
        random_mdp(30, 4, 10, gamma=0.9, n_successors=5, sparse=True),
    ]


def same_result(a, b):
    for name in ("v", "q", "policy", "history"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.iterations == b.iterations and a.converged == b.converged


@pytest.mark.parametrize(
    "kind,block_bytes",
    [
        pytest.param("compiled", None, marks=needs_numba),
        ("blocked", 1),
        ("blocked", 150),
        ("blocked", 700),
        ("blocked", 10**6),
    ],
)
def test_the_sweeps_of_dp_large_do_not_change_a_single_bit(monkeypatch, kind, block_bytes):
    """The compiled sweep, and blocks of one state, a few states (an uneven last block) or a single
    block: the floats of the plain loops of rlcourse.dp, value iteration and modified policy iteration."""
    for mdp in large_cases():
        with monkeypatch.context() as patch:
            use(patch, "plain")
            plain = value_iteration(mdp, tol=1e-9), modified_policy_iteration(mdp, k=3, tol=1e-9)
        with monkeypatch.context() as patch:
            use(patch, kind, block_bytes)
            sweeps = dp_large._Sweeps(mdp)
            assert kind_of(sweeps) == kind
            if kind == "blocked":
                assert (len(sweeps.blocks) > 1) == (block_bytes < 10**6)
                assert sum(s1 - s0 for s0, s1, *_ in sweeps.blocks) == mdp.n_states
            fast = value_iteration(mdp, tol=1e-9), modified_policy_iteration(mdp, k=3, tol=1e-9)
        for a, b in zip(plain, fast):
            same_result(a, b)
            np.testing.assert_array_equal(b.v, b.q.max(axis=1))


@pytest.mark.parametrize("mdp", large_cases(), ids=lambda mdp: f"{mdp.n_states}x{mdp.n_actions}")
def test_the_small_mdp_shortcuts_of_the_blocked_sweeps_give_the_same_bits(monkeypatch, mdp):
    """Greedy actions by one np.argmax, and evaluation sweeps on all of P, against the general way."""
    monkeypatch.setattr(dp_large, "compiled_kernels", lambda: None)
    results = []
    for argmax_states, full_rows in ((400, 2000), (0, 0)):
        monkeypatch.setattr(dp_large, "_ARGMAX_MAX_STATES", argmax_states)
        monkeypatch.setattr(dp_large, "_FULL_PRODUCT_MAX_ROWS", full_rows)
        results.append((value_iteration(mdp, tol=1e-9), modified_policy_iteration(mdp, k=3, tol=1e-9)))
    for a, b in zip(*results):
        same_result(a, b)


def test_one_block_holds_a_small_mdp(monkeypatch):
    monkeypatch.setattr(dp_large, "compiled_kernels", lambda: None)
    assert len(dp_large._Sweeps(grid_world(20, 20)).blocks) == 1  # 400 states in one block of at most 1 MiB
    assert len(dp_large._Sweeps(grid_world(100, 100)).blocks) > 1


@pytest.mark.parametrize("kind", kinds("compiled", "blocked"))
def test_a_sweep_is_the_max_and_the_greedy_actions_of_bellman_backup(monkeypatch, kind):
    """Bit for bit: out == bellman_backup(mdp, v).max(axis=1), the policy its first argmax."""
    use(monkeypatch, kind)
    rng = np.random.default_rng(11)
    for mdp in large_cases():
        sweeps = dp_large._Sweeps(mdp)
        assert kind_of(sweeps) == kind
        v = rng.standard_normal(mdp.n_states)
        out = np.empty(mdp.n_states)
        policy = np.full(mdp.n_states, -1)
        change = sweeps.sweep(v, out, policy)
        q = bellman_backup(mdp, v)
        np.testing.assert_array_equal(out, q.max(axis=1))
        np.testing.assert_array_equal(policy, np.argmax(q, axis=1))
        assert change == np.max(np.abs(out - v))
        out_without = np.empty(mdp.n_states)
        assert sweeps.sweep(v, out_without) == change  # without greedy actions: the same sweep
        np.testing.assert_array_equal(out_without, out)


@pytest.mark.parametrize("compiled", [pytest.param(True, marks=needs_numba), False])
def test_a_policy_backup_is_the_lectures_formula(monkeypatch, compiled):
    """dp_large's evaluation sweeps compute r_pi + gamma * (P_pi @ u), to the bit."""
    if not compiled:
        monkeypatch.setattr(dp_large, "compiled_kernels", lambda: None)
    rng = np.random.default_rng(3)
    for mdp in large_cases():
        P_pi, r_pi = policy_chain(mdp, rng.integers(0, mdp.n_actions, mdp.n_states))
        u = rng.standard_normal(mdp.n_states)
        np.testing.assert_array_equal(dp_large._affine(P_pi, u, mdp.gamma, r_pi), r_pi + mdp.gamma * (P_pi @ u))


@pytest.mark.parametrize("kind", kinds("compiled", "blocked"))
@pytest.mark.parametrize("A", [1, 2, 3, 7, 300])
def test_greedy_actions_of_the_sweeps_break_ties_like_argmax(monkeypatch, kind, A):
    """The lowest index among equal maxima, with many ties: integer rewards, one successor per row and
    integer values with gamma = 1/2, so that every action value is exact; A = 300 needs a uint16 count
    in the blocked sweep."""
    use(monkeypatch, kind)
    rng = np.random.default_rng(A)
    S = 40
    P = np.zeros((S, A, S))
    P[np.arange(S)[:, None], np.arange(A), rng.integers(0, S, size=(S, A))] = 1.0
    mdp = TabularMDP(P, rng.integers(0, 3, size=(S, A)).astype(float), 0.5).to_sparse()
    sweeps = dp_large._Sweeps(mdp)
    assert kind_of(sweeps) == kind
    v = 2.0 * rng.integers(0, 2, size=S)
    out, policy = np.empty(S), np.full(S, -1)
    sweeps.sweep(v, out, policy)
    q = bellman_backup(mdp, v)
    assert len(np.unique(q)) <= 5 and (np.sum(q == q.max(axis=1, keepdims=True), axis=1) > 1).any() == (A > 1)
    np.testing.assert_array_equal(policy, np.argmax(q, axis=1))
    np.testing.assert_array_equal(out, q.max(axis=1))


@pytest.mark.parametrize("kind", kinds(*KINDS))
def test_a_nan_change_is_never_convergence(monkeypatch, kind):
    """A NaN in one state makes the sweep's change NaN, as abs and max of the whole would."""
    use(monkeypatch, kind)
    mdp = grid_world(12, 12)
    v0 = policy_iteration(mdp).v.copy()  # the answer, except in one state
    v0[70] = np.nan
    with pytest.warns(ConvergenceWarning, match="value_iteration did not converge"):
        result = value_iteration(mdp, v0=v0, max_iter=3)
    assert np.isnan(result.history).all() and not result.converged
    assert np.isnan(result.v[[70, 71, 69]]).all()  # the NaN spreads to the neighbours, as in every sweep


@needs_numba
def test_the_compiled_kernels_take_32_and_64_bit_indices():
    """scipy uses int64 index arrays for matrices beyond 2**31 entries: the same sweep, the same bits."""
    kernels = dp_large.compiled_kernels()
    mdp = random_mdp(50, 3, 5, gamma=0.9, n_successors=4, sparse=True)
    P = mdp.P_cont
    v = np.random.default_rng(5).standard_normal(50)
    results = []
    for dtype in (np.int32, np.int64):
        out, policy, y = np.empty(50), np.empty(50, dtype=np.intp), np.empty(150)
        indptr, indices = dp_large.unsigned(P.indptr.astype(dtype)), dp_large.unsigned(P.indices.astype(dtype))
        assert indices.dtype == (np.uint32 if dtype is np.int32 else np.uint64)
        change = kernels.sweep(indptr, indices, P.data, mdp.R.ravel(), 0.9, v, out, 3, policy)
        kernels.affine(indptr, indices, P.data, mdp.R.ravel(), 0.9, v, y)
        twice = kernels.policy_sweeps(indptr, indices, P.data, mdp.R.ravel(), 0.9, 3, policy, v, 2)
        results.append((change, out, policy, y, twice))
        np.testing.assert_array_equal(out, bellman_backup(mdp, v).max(axis=1))
        np.testing.assert_array_equal(y, bellman_backup(mdp, v).ravel())
        P_pi, r_pi = policy_chain(mdp, policy)
        once = r_pi + 0.9 * (P_pi @ v)
        np.testing.assert_array_equal(twice, r_pi + 0.9 * (P_pi @ once))  # the lecture's T_pi, twice
    assert results[0][0] == results[1][0]
    for a, b in zip(results[0][1:], results[1][1:]):
        np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------
# Storage and the terminal convention
# ----------------------------------------------------------------------


def test_sparse_storage_is_canonical_csr_float64_and_read_only():
    # Duplicates (row 0 twice), unsorted columns, an explicit zero, integer data as COO.
    rows = np.array([0, 0, 0, 1, 1, 2, 3, 3])
    cols = np.array([1, 1, 0, 1, 0, 0, 1, 0])
    vals = np.array([1, 1, 0, 1, 1, 2, 2, 0]) / 2
    coo = scipy.sparse.coo_array((vals, (rows, cols)), shape=(4, 2))
    mdp = TabularMDP(coo, np.zeros((2, 2)), 0.9)
    P = mdp.P
    assert isinstance(P, scipy.sparse.csr_array) and P.dtype == np.float64
    assert P.has_canonical_format and P.nnz == 5  # duplicates summed, the zeros dropped
    np.testing.assert_array_equal(P.toarray(), [[0.0, 1.0], [0.5, 0.5], [1.0, 0.0], [0.0, 1.0]])
    for arr in (P.data, P.indices, P.indptr):
        assert not arr.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        P.data[0] = 0.5
    assert (mdp.n_states, mdp.n_actions) == (2, 2)


def test_caller_matrix_is_copied():
    P = scipy.sparse.csr_matrix(np.eye(2)[[0, 1, 1, 0]])  # the old matrix class is accepted too
    mdp = TabularMDP(P, np.zeros((2, 2)), 0.9)
    P.data[:] = 7.0
    assert mdp.P.data.max() == 1.0
    assert isinstance(mdp.P, scipy.sparse.csr_array)


def test_sparse_continuation_has_empty_terminal_rows():
    mdp = russell_norvig_4x3().to_sparse()
    rows = mdp.P_cont.toarray().reshape(11, 4, 11)
    np.testing.assert_array_equal(rows[mdp.terminal], 0.0)
    np.testing.assert_array_equal(rows[~mdp.terminal], russell_norvig_4x3().P[~mdp.terminal])
    assert np.diff(mdp.P_cont.indptr).reshape(11, 4)[mdp.terminal].sum() == 0
    np.testing.assert_array_equal(mdp.P.toarray().reshape(11, 4, 11), russell_norvig_4x3().P)  # P as given
    no_terminals = random_mdp(4, 2, 0, sparse=True)
    assert no_terminals.P_cont is no_terminals.P


def test_replace_revalidates_a_sparse_mdp():
    mdp = dataclasses.replace(russell_norvig_4x3().to_sparse(), gamma=0.5)
    assert mdp.is_sparse and mdp.gamma == 0.5
    with pytest.raises(ValueError, match="gamma"):
        dataclasses.replace(mdp, gamma=1.5)


def test_from_state_rewards_and_costs_accept_sparse():
    P = scipy.sparse.csr_array(np.eye(2)[[1, 1, 1, 1]])  # both actions go to state 1
    mdp = TabularMDP.from_state_rewards(P, [-1.0, 2.0], 0.5, terminal=[False, True])
    np.testing.assert_array_equal(mdp.R, [[-1.0, -1.0], [2.0, 2.0]])
    np.testing.assert_allclose(value_iteration(mdp).v, [-1.0 + 0.5 * 2.0, 2.0])
    costs = TabularMDP.from_costs(P, [[1.0, 2.0], [3.0, 4.0]], alpha=0.5, terminal=[False, True])
    np.testing.assert_allclose(-value_iteration(costs).v, [1.0 + 0.5 * 3.0, 3.0])
    with pytest.raises(ValueError, match=re.escape("r_s must have shape (S,) with S = P.shape[1] for a sparse P")):
        TabularMDP.from_state_rewards(P, [1.0, 2.0, 3.0], 0.5)


# ----------------------------------------------------------------------
# Validation of the sparse form: one test per error, each naming the culprit
# ----------------------------------------------------------------------

LABELS = dict(state_labels=[(1, 1), (1, 2)], action_labels=["up", "down"])
R_OK = np.zeros((2, 2))


def sparse_ok():
    # rows: (s=(1,1), up), ((1,1), down), ((1,2), up), ((1,2), down)
    return np.array([[1.0, 0.0], [0.2, 0.8], [0.0, 1.0], [0.5, 0.5]])


def make(P, **kwargs):
    return TabularMDP(scipy.sparse.csr_array(P), kwargs.pop("R", R_OK), 0.9, **LABELS, **kwargs)


def test_sparse_negative_entry_names_state_action_and_next_state():
    P = sparse_ok()
    P[3] = [1.25, -0.25]
    with pytest.raises(ValueError, match=re.escape("P[s=(1,2), a='down', s'=(1,2)] = -0.25 is negative")):
        make(P)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_sparse_non_finite_entry_names_state_action_and_next_state(bad):
    P = sparse_ok()
    P[1, 0] = bad
    with pytest.raises(ValueError, match=re.escape(f"P[s=(1,1), a='down', s'=(1,1)] = {bad} is not finite")):
        make(P)


def test_sparse_row_not_summing_to_one_names_state_and_action():
    P = sparse_ok()
    P[2] = [0.0, 0.9]
    with pytest.raises(ValueError, match=re.escape("P[s=(1,2), a='up'] sums to 0.9, not 1 (tolerance 1e-08)")):
        make(P)


def test_sparse_empty_row_names_state_and_action():
    P = sparse_ok()
    P[1] = 0.0
    with pytest.raises(ValueError, match=re.escape("P[s=(1,1), a='down'] sums to 0, not 1")):
        make(P)


def test_sparse_row_sum_tolerance_is_1e_8():
    P = sparse_ok()
    P[2] = [0.0, 1.0 + 5e-9]
    make(P)
    P[2] = [0.0, 1.0 + 2e-8]
    with pytest.raises(ValueError, match=r"P\[s=\(1,2\), a='up'\] sums to 1.00000002"):
        make(P)


def test_sparse_duplicates_are_summed_before_validation():
    # (s=0, a=0) -> 0 given as 0.5 + 0.5: one entry, probability 1.
    coo = scipy.sparse.coo_array(
        ([0.5, 0.5, 1.0, 1.0, 0.6, 0.6], ([0, 0, 1, 2, 3, 3], [0, 0, 1, 1, 1, 1])), shape=(4, 2)
    )
    with pytest.raises(ValueError, match=re.escape("P[s=(1,2), a='down'] sums to 1.2")):
        TabularMDP(coo, R_OK, 0.9, **LABELS)


def test_sparse_rows_must_be_a_multiple_of_the_states():
    with pytest.raises(
        ValueError,
        match=re.escape(
            "a sparse P must have shape (S * A, S), row s * A + a holding P[s, a, :]; got shape (3, 2), "
            "and 3 rows are not a multiple of S = 2"
        ),
    ):
        TabularMDP(scipy.sparse.csr_array(np.eye(2)[[0, 1, 1]]), np.zeros((2, 1)), 0.9)


def test_sparse_R_shape_must_match():
    with pytest.raises(ValueError, match=re.escape("R must have shape (S, A) = (2, 2) to match P; got shape (2, 3)")):
        make(sparse_ok(), R=np.zeros((2, 3)))


def test_sparse_needs_states_and_actions():
    with pytest.raises(ValueError, match="at least one state and one action"):
        TabularMDP(scipy.sparse.csr_array((0, 0)), np.zeros((0, 0)), 0.9)


def test_sparse_must_be_numeric():
    with pytest.raises(ValueError, match="P must be a numeric array: got a sparse matrix of dtype complex128"):
        TabularMDP(scipy.sparse.csr_array(sparse_ok().astype(complex)), R_OK, 0.9)


def test_sparse_validation_reports_the_first_bad_pair_among_many():
    """The check is vectorised: a large matrix with one bad row deep inside is found and named."""
    mdp = grid_world(100, 100)
    P = mdp.P.tolil()
    row = mdp.state_index((37, 58)) * 4 + 2  # action "down"
    P[row, P.rows[row][0]] += 0.01
    with pytest.raises(ValueError, match=re.escape("P[s=(37,58), a='down'] sums to 1.01")):
        TabularMDP(P, mdp.R, mdp.gamma, state_labels=mdp.state_labels, action_labels=mdp.action_labels)


def test_sparse_terminal_mask_is_validated():
    with pytest.raises(ValueError, match=re.escape("terminal must be a boolean mask of shape (S,) = (2,)")):
        make(sparse_ok(), terminal=[True])


# ----------------------------------------------------------------------
# Exact evaluation of large sparse MDPs: the Krylov solver's guarantee
# ----------------------------------------------------------------------


@pytest.mark.parametrize("solver", ["iterative", "krylov"])
@pytest.mark.parametrize("gamma", [0.9, 0.99])
@pytest.mark.parametrize("tol", [1e-4, 1e-8, 1e-11])
def test_large_problem_solvers_meet_their_sup_norm_bound(solver, gamma, tol):
    mdp = grid_world(25, 40, walls=[(10, r) for r in range(1, 20)], gamma=gamma)
    rng = np.random.default_rng(1)
    for policy in (np.zeros(mdp.n_states, dtype=int), rng.integers(0, 4, mdp.n_states)):
        direct = policy_evaluation_exact(mdp, policy, solver="direct")
        approx = policy_evaluation_exact(mdp, policy, solver=solver, tol=tol)
        assert np.max(np.abs(approx - direct)) <= tol
        if tol == 1e-4:  # the bound is not vacuous: the error is a sizeable part of it
            assert np.max(np.abs(approx - direct)) > 1e-4 * tol


def test_krylov_evaluation_on_a_dense_mdp_and_at_gamma_one():
    mdp = russell_norvig_4x3()
    policy = proper_policy(mdp)
    exact = policy_evaluation_exact(mdp, policy)
    np.testing.assert_allclose(policy_evaluation_exact(mdp, policy, solver="krylov", tol=1e-12), exact, atol=1e-10)
    np.testing.assert_allclose(
        policy_evaluation_exact(mdp.to_sparse(), policy, solver="krylov", tol=1e-12), exact, atol=1e-10
    )


def test_auto_solver_switches_at_the_documented_threshold(monkeypatch):
    calls = []
    for name in ("_iterate_chain", "_krylov"):
        real = getattr(dp_large, name)
        monkeypatch.setattr(dp_large, name, lambda *a, _real=real, _name=name: calls.append(_name) or _real(*a))
    for gamma, large in ((0.9, "_iterate_chain"), (1.0, "_krylov")):
        mdp = grid_world(10, 10, gamma=gamma)
        calls.clear()
        monkeypatch.setattr(dp_large, "DIRECT_SOLVE_MAX_STATES", 100)
        policy_evaluation_exact(mdp, proper_policy(mdp))
        assert calls == []
        monkeypatch.setattr(dp_large, "DIRECT_SOLVE_MAX_STATES", 99)
        v = policy_evaluation_exact(mdp, proper_policy(mdp))
        assert calls == [large]
        np.testing.assert_allclose(v, policy_evaluation_exact(mdp, proper_policy(mdp), solver="direct"), atol=1e-9)


@pytest.mark.parametrize("compiled", [pytest.param(True, marks=needs_numba), False])
def test_policy_iteration_with_iterative_evaluations(monkeypatch, compiled):
    """Policy iteration on a sparse grid world with every evaluation iterative, warm-started
    (the policy's backups compiled or scipy's)."""
    mdp = grid_world(30, 30, walls=[(15, r) for r in range(5, 30)])
    reference = policy_iteration(mdp)
    monkeypatch.setattr(dp_large, "DIRECT_SOLVE_MAX_STATES", 10)
    if not compiled:
        monkeypatch.setattr(dp_large, "compiled_kernels", lambda: None)
    krylov = policy_iteration(mdp)
    assert krylov.converged
    np.testing.assert_array_equal(krylov.history, reference.history)
    np.testing.assert_allclose(krylov.v, reference.v, atol=1e-10)


def test_unknown_solver():
    with pytest.raises(ValueError, match="solver must be 'auto', 'direct', 'iterative' or 'krylov'; got 'lu'"):
        policy_evaluation_exact(two_state(), [0, 0], solver="lu")


def test_iterative_solver_needs_gamma_below_one():
    with pytest.raises(ValueError, match="solver='iterative' needs gamma < 1"):
        policy_evaluation_exact(russell_norvig_4x3(), proper_policy(russell_norvig_4x3()), solver="iterative")


def test_evaluation_tolerance_must_be_positive():
    with pytest.raises(ValueError, match="tol must be a finite number > 0"):
        policy_evaluation_exact(two_state(), [0, 0], tol=0.0)


# ----------------------------------------------------------------------
# Modified policy iteration
# ----------------------------------------------------------------------


@pytest.mark.parametrize("sparse", [False, True])
def test_modified_policy_iteration_with_k_zero_is_value_iteration(sparse):
    mdp = random_mdp(20, 3, rng=2, gamma=0.95, sparse=sparse)
    mpi = modified_policy_iteration(mdp, k=0, tol=1e-7)
    vi = value_iteration(mdp, tol=1e-7)
    np.testing.assert_array_equal(mpi.v, vi.v)
    np.testing.assert_array_equal(mpi.q, vi.q)
    np.testing.assert_array_equal(mpi.history, vi.history)
    assert mpi.iterations == vi.iterations


@pytest.mark.parametrize("sparse", [False, True])
def test_modified_policy_iteration_with_large_k_is_policy_iteration(sparse):
    """With many evaluation sweeps each improvement acts on v_pi: the rounds of PI."""
    mdp = random_mdp(15, 4, rng=3, gamma=0.5, sparse=sparse)
    pi = policy_iteration(mdp, np.zeros(15, dtype=int))
    # From v0 = v of PI's start policy, the first improvement is PI's first one, and so on.
    v0 = policy_evaluation_exact(mdp, np.zeros(15, dtype=int))
    mpi = modified_policy_iteration(mdp, k=200, tol=1e-12, v0=v0)
    assert mpi.iterations <= pi.iterations + 1
    np.testing.assert_allclose(mpi.v, pi.v, atol=1e-11)
    np.testing.assert_array_equal(mpi.policy, pi.policy)


@pytest.mark.parametrize("k", [1, 5, 20, 100])
@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99])
def test_modified_policy_iteration_guarantees(k, gamma):
    """||v - v*|| <= tol for the returned values and ||v_pi - v*|| <= 2 tol for the greedy policy."""
    for mdp in (
        random_mdp(25, 3, rng=int(100 * gamma) + k, gamma=gamma, n_successors=4, sparse=True),
        russell_norvig_4x3(gamma=gamma),
        grid_world(8, 8, gamma=gamma),
    ):
        v_star = policy_iteration(mdp).v
        for tol in (1e-2, 1e-6):
            result = modified_policy_iteration(mdp, k=k, tol=tol)
            assert result.converged
            assert np.max(np.abs(result.v - v_star)) <= tol
            assert np.max(np.abs(policy_evaluation_exact(mdp, result.policy) - v_star)) <= 2 * tol
            threshold = tol * (1 - gamma) / gamma
            assert result.history[-1] <= threshold and (result.history[:-1] > threshold).all()
            np.testing.assert_array_equal(result.v, result.q.max(axis=1))


def test_modified_policy_iteration_agrees_with_value_and_policy_iteration():
    for seed in range(10):
        dense = random_mdp(18, 3, seed, gamma=0.9, n_successors=3)
        sparse = random_mdp(18, 3, seed, gamma=0.9, n_successors=3, sparse=True)
        pi = policy_iteration(dense)
        vi = value_iteration(sparse, tol=1e-10)
        for mdp in (dense, sparse):
            mpi = modified_policy_iteration(mdp, k=7, tol=1e-10)
            np.testing.assert_allclose(mpi.v, pi.v, atol=1e-10)
            np.testing.assert_allclose(mpi.v, vi.v, atol=2e-10)
            assert is_greedy(mpi.policy, pi.q, atol=1e-8)


def test_modified_policy_iteration_needs_fewer_improvements_than_value_iteration_sweeps():
    mdp = grid_world(20, 20)
    vi = value_iteration(mdp, tol=1e-6)
    mpi = modified_policy_iteration(mdp, k=20, tol=1e-6)
    assert mpi.iterations * 4 < vi.iterations
    np.testing.assert_allclose(mpi.v, vi.v, atol=2e-6)


def test_modified_policy_iteration_at_gamma_one_on_4x3():
    mdp = russell_norvig_4x3()
    result = modified_policy_iteration(mdp, k=5, tol=1e-12)
    np.testing.assert_allclose(result.v, policy_iteration(mdp).v, atol=1e-9)


def test_modified_policy_iteration_stopped_early_warns_and_stays_consistent():
    mdp = grid_world(10, 10)
    with pytest.warns(ConvergenceWarning, match="modified_policy_iteration did not converge in max_iter=2"):
        result = modified_policy_iteration(mdp, max_iter=2)
    assert not result.converged and result.iterations == 2 and result.history.shape == (2,)
    np.testing.assert_array_equal(result.v, result.q.max(axis=1))
    assert not result.v.flags.writeable


def test_modified_policy_iteration_does_not_warn_when_converged():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        modified_policy_iteration(grid_world(6, 6))


@pytest.mark.parametrize("k,error", [(-1, ValueError), (2.5, ValueError), (True, ValueError)])
def test_modified_policy_iteration_k_must_be_a_non_negative_integer(k, error):
    with pytest.raises(error, match=f"k must be a non-negative integer; got {k!r}"):
        modified_policy_iteration(two_state(), k=k)


def test_modified_policy_iteration_checks_tol_max_iter_and_v0():
    with pytest.raises(ValueError, match="tol must be a finite number > 0"):
        modified_policy_iteration(two_state(), tol=0)
    with pytest.raises(ValueError, match="max_iter must be an integer >= 1"):
        modified_policy_iteration(two_state(), max_iter=0)
    with pytest.raises(ValueError, match=re.escape("v0 must have shape (S,) = (2,)")):
        modified_policy_iteration(two_state(), v0=np.zeros(3))


def test_progress_bars_can_be_switched_on():
    for mdp in (grid_world(5, 5), grid_world(5, 5).to_dense()):
        for solver in (value_iteration, policy_iteration, modified_policy_iteration):
            np.testing.assert_array_equal(solver(mdp, progress=True).v, solver(mdp).v)


# ----------------------------------------------------------------------
# Grid worlds built directly in sparse form
# ----------------------------------------------------------------------


def per_cell_grid(layout, terminals, reward, noise):
    """The original cell-by-cell construction of the grid model, as a reference."""
    rows = list(layout)
    height = len(rows)
    coords, cells = [], []
    for row in range(1, height + 1):
        for col, char in enumerate(rows[height - row], start=1):
            if char != "#":
                coords.append((col, row))
                cells.append(char)
    index = {c: i for i, c in enumerate(coords)}
    actions = [(0, 1), (1, 0), (0, -1), (-1, 0)]
    S = len(coords)
    P = np.zeros((S, 4, S))
    for s in range(S):
        if cells[s] in terminals:
            P[s, :, s] = 1.0
            continue
        for a in range(4):
            for d, p in ((a, 1 - noise), ((a - 1) % 4, noise / 2), ((a + 1) % 4, noise / 2)):
                col, row = coords[s]
                P[s, a, index.get((col + actions[d][0], row + actions[d][1]), s)] += p
    r_s = np.array([terminals[c] if c in terminals else reward for c in cells])
    return P, r_s, coords


def random_layout(rng, height, width):
    """Free and blocked cells, one '+' exit and (if there is room) one '-' exit."""
    grid = rng.choice(list("...#"), size=(height, width))
    cells = rng.permutation(height * width)
    grid.flat[cells[0]] = "+"
    if cells.size > 2:
        grid.flat[cells[1]] = "-"
    return ["".join(line) for line in grid]


@pytest.mark.parametrize("seed", range(12))
def test_vectorised_grid_model_equals_the_per_cell_construction(seed):
    rng = np.random.default_rng(seed)
    height, width = rng.integers(1, 7), rng.integers(2, 8)
    layout = random_layout(rng, height, width)
    if all(c == "#" for c in "".join(layout)):
        return
    noise = float(rng.choice([0.0, 0.1, 0.2, 1 / 3, 0.5, 1.0]))
    terminals = {"+": 1.0, "-": -1.0}
    try:
        model = grid_model(layout, terminals, -0.04, noise)
    except ValueError:  # no non-terminal cell to start from
        return
    P, r_s, coords = per_cell_grid(layout, terminals, -0.04, noise)
    np.testing.assert_array_equal(model.P, P)  # bit for bit
    np.testing.assert_array_equal(model.r_s, r_s)
    assert list(model.coords) == coords


def test_grid_world_is_the_4x3_world():
    reference = russell_norvig_4x3()
    for sparse in (False, True):
        mdp = grid_world(3, 4, walls=[(2, 2)], gamma=1.0, sparse=sparse)
        P = mdp.P.toarray().reshape(11, 4, 11) if sparse else mdp.P
        np.testing.assert_array_equal(P, reference.P)
        np.testing.assert_array_equal(mdp.R, reference.R)
        np.testing.assert_array_equal(mdp.terminal, reference.terminal)
        assert mdp.state_labels == reference.state_labels and mdp.action_labels == reference.action_labels


@pytest.mark.parametrize("seed", range(10))
def test_grid_world_dense_equals_sparse_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    n_rows, n_cols = int(rng.integers(1, 9)), int(rng.integers(2, 9))
    cells = [(c, r) for c in range(1, n_cols + 1) for r in range(1, n_rows + 1)]
    picks = rng.permutation(len(cells))
    terminals = {cells[picks[0]]: 1.0}
    if len(cells) > 3:
        terminals[cells[picks[1]]] = -1.0
    walls = [cells[i] for i in picks[2:] if rng.random() < 0.25]
    noise = float(rng.choice([0.0, 0.2, 0.5, 0.9]))
    kwargs = dict(walls=walls, terminals=terminals, reward=-0.1, noise=noise, gamma=0.9)
    dense = grid_world(n_rows, n_cols, sparse=False, **kwargs)
    sparse = grid_world(n_rows, n_cols, **kwargs)
    S = dense.n_states
    np.testing.assert_array_equal(sparse.P.toarray().reshape(S, 4, S), dense.P)
    np.testing.assert_array_equal(sparse.R, dense.R)
    np.testing.assert_array_equal(sparse.terminal, dense.terminal)
    assert sparse.state_labels == dense.state_labels
    assert sparse.P.has_canonical_format and (sparse.P.data > 0).all()
    # ...and the dense one is the grid model of the same layout.
    layout = [
        "".join(
            "#" if (c, r) in walls else "+" if terminals.get((c, r)) == 1.0 else "-" if (c, r) in terminals else "."
            for c in range(1, n_cols + 1)
        )
        for r in range(n_rows, 0, -1)
    ]
    if (~dense.terminal).any():
        model = grid_model(layout, {"+": 1.0, "-": -1.0}, -0.1, noise)
        np.testing.assert_array_equal(model.P, dense.P)


def test_grid_world_has_three_successors_per_action_inside():
    mdp = grid_world(5, 6, terminals={(6, 5): 1.0}, noise=0.2)
    s = mdp.state_index((3, 3))
    row = mdp.P[[s * 4 + 0]]  # up from (3,3): (3,4) 0.8, (2,3) 0.1, (4,3) 0.1
    got = {mdp.state_labels[t]: p for t, p in zip(row.indices, row.data)}
    assert got == pytest.approx({(3, 4): 0.8, (2, 3): 0.1, (4, 3): 0.1})
    assert (
        np.diff(mdp.P.indptr).reshape(-1, 4)[[mdp.state_index((c, r)) for c in (2, 3, 4, 5) for r in (2, 3, 4)]] == 3
    ).all()


def test_grid_world_default_terminals_and_gamma():
    mdp = grid_world(4, 5)
    assert [mdp.state_labels[s] for s in np.flatnonzero(mdp.terminal)] == [(5, 3), (5, 4)]
    assert mdp.R[mdp.state_index((5, 4)), 0] == 1.0 and mdp.R[mdp.state_index((5, 3)), 0] == -1.0
    assert mdp.gamma == 0.99 and mdp.is_sparse
    one_row = grid_world(1, 3)
    assert [one_row.state_labels[s] for s in np.flatnonzero(one_row.terminal)] == [(3, 1)]


@pytest.mark.parametrize(
    "args,kwargs,message",
    [
        ((0, 3), {}, "n_rows must be an integer >= 1; got 0"),
        ((1, 1), {}, "a grid world needs at least two cells"),
        ((3, 3), {"walls": [(4, 1)]}, re.escape("wall cell (4,1) is outside the 3 x 3 grid (columns 1..3, rows 1..3)")),
        ((3, 3), {"terminals": {(0, 2): 1.0}}, re.escape("terminal cell (0,2) is outside the 3 x 3 grid")),
        ((3, 3), {"walls": [(3, 3)]}, re.escape("terminal cell (3, 3) is also a wall")),
        ((3, 3), {"noise": 1.5}, re.escape("noise must be in [0, 1]; got 1.5")),
        ((3, 3), {"reward": np.nan}, "reward must be a finite number"),
    ],
)
def test_grid_world_errors(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        grid_world(*args, **kwargs)


def test_grid_world_sizes_must_be_integers():
    with pytest.raises(ValueError, match="n_cols must be an integer >= 1; got 2.5"):
        grid_world(3, 2.5)


def test_large_grid_is_built_without_a_dense_array():
    """A 300 x 300 grid (9 x 10^4 states): a dense P would need 260 GB."""
    mdp = grid_world(300, 300)
    assert mdp.is_sparse and mdp.n_states == 90_000
    assert mdp.P.nnz <= 3 * 4 * 90_000
    counts = np.diff(mdp.P.indptr)
    assert counts.min() >= 1 and counts.max() <= 3
    np.testing.assert_allclose(mdp.P @ np.ones(90_000), 1.0, atol=1e-12)
