"""Tests of rlcourse.nn: backpropagation against finite differences, optimisers
against their update formulas, fitting against closed forms, and every error path."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from rlcourse import nn


def rel_error(a: np.ndarray, b: np.ndarray) -> float:
    """||a - b|| / (||a|| + ||b||), 0 when both are zero."""
    denom = np.linalg.norm(a) + np.linalg.norm(b)
    return 0.0 if denom == 0 else float(np.linalg.norm(a - b) / denom)


def toy_batch(n_in: int, n_out: int, n: int = 7, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, n_in)), rng.normal(size=(n, n_out))


# ----------------------------------------------------------------------
# Backpropagation = finite differences, for every activation and loss
# ----------------------------------------------------------------------


@pytest.mark.parametrize("hidden", nn.ACTIVATIONS)
@pytest.mark.parametrize("output", nn.ACTIVATIONS)
@pytest.mark.parametrize("loss", nn.LOSSES)
def test_backprop_matches_central_differences(hidden, output, loss):
    # Three dense layers, so every kind of layer position (first, middle, last) is checked.
    net = nn.init_mlp([3, 5, 4, 2], hidden=hidden, output=output, rng=1)
    for b in net.biases:  # non-zero biases, so that their gradients are not trivially structured
        b[:] = np.random.default_rng(2).normal(scale=0.3, size=b.shape)
    X, y = toy_batch(3, 2)
    if loss == "huber":
        y = y * 3  # some residuals beyond delta = 1, some inside: both branches are checked
    _, exact = nn.loss_and_gradients(net, X, y, loss)
    approx = nn.numerical_gradients(net, X, y, loss)
    for name, e, a in zip(("W", "b") * 3, exact.params(), approx.params()):
        assert e.shape == a.shape
        assert rel_error(e, a) < 1e-6, (name, rel_error(e, a))


def test_huber_exercises_both_branches_in_the_gradient_check():
    net = nn.init_mlp([3, 5, 4, 2], rng=1)
    X, y = toy_batch(3, 2)
    r = np.abs(nn.predict(net, X) - 3 * y)
    assert (r < 1).any() and (r > 1).any()


@pytest.mark.parametrize("name", nn.ACTIVATIONS)
def test_activation_derivative_matches_central_differences(name):
    z = np.linspace(-6, 6, 101) + 0.013  # avoid the ReLU kink at 0 exactly
    eps = 1e-6
    numeric = (nn.activation(name, z + eps) - nn.activation(name, z - eps)) / (2 * eps)
    exact = nn.activation_derivative(name, z, nn.activation(name, z))
    assert rel_error(exact, numeric) < 1e-8


@pytest.mark.parametrize("loss", nn.LOSSES)
def test_loss_gradient_matches_central_differences(loss):
    rng = np.random.default_rng(3)
    pred, target = rng.normal(scale=2, size=(6, 2)), rng.normal(size=(6, 2))
    f = {"mse": nn.mse_loss, "huber": nn.huber_loss}[loss]
    _, grad = f(pred, target)
    numeric = np.zeros_like(pred)
    eps = 1e-6
    for j in np.ndindex(pred.shape):
        e = np.zeros_like(pred)
        e[j] = eps
        numeric[j] = (f(pred + e, target)[0] - f(pred - e, target)[0]) / (2 * eps)
    assert rel_error(grad, numeric) < 1e-8


def test_mse_and_huber_closed_forms():
    pred, target = np.array([0.0, 0.5, -3.0]), np.zeros(3)
    assert nn.mse_loss(pred, target)[0] == pytest.approx((0.25 + 9) / 3)
    # 0.5 r^2 inside |r| <= 1, |r| - 0.5 outside
    assert nn.huber_loss(pred, target)[0] == pytest.approx((0 + 0.125 + 2.5) / 3)
    # delta scales the linear part: delta (|r| - delta / 2)
    assert nn.huber_loss(pred, target, delta=2.0)[0] == pytest.approx((0 + 0.125 + 2 * (3 - 1)) / 3)
    # inside the quadratic zone Huber is half the squared error
    small = np.array([0.1, -0.2])
    assert nn.huber_loss(small, 0 * small)[0] == pytest.approx(0.5 * nn.mse_loss(small, 0 * small)[0])


def test_backprop_of_a_linear_model_is_the_least_squares_gradient():
    # One identity layer: d/dW mean((XW + b - y)^2) = 2/N X^T (XW + b - y).
    X, y = toy_batch(4, 1, n=10)
    net = nn.init_mlp([4, 1], output="identity", rng=0)
    _, g = nn.loss_and_gradients(net, X, y)
    r = X @ net.weights[0] + net.biases[0] - y
    np.testing.assert_allclose(g.weights[0], 2 / 10 * X.T @ r, rtol=1e-12)
    np.testing.assert_allclose(g.biases[0], 2 / 10 * r.sum(axis=0), rtol=1e-12)


# ----------------------------------------------------------------------
# Activations are numerically stable
# ----------------------------------------------------------------------


def test_sigmoid_and_softplus_are_stable_and_exact_at_extremes():
    z = np.array([-1e4, -800.0, -40.0, -1.0, 0.0, 1.0, 40.0, 800.0, 1e4])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warnings
        s = nn.sigmoid(z)
        sp = nn.softplus(z)
    reference_s = [1 / (1 + math.exp(-v)) if v > -700 else 0.0 for v in z]
    reference_sp = [math.log1p(math.exp(v)) if v < 700 else v for v in z]
    np.testing.assert_allclose(s, reference_s, rtol=1e-15, atol=1e-300)
    np.testing.assert_allclose(sp, reference_sp, rtol=1e-15, atol=1e-300)
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(sp))
    assert 0 < sp[2] < 1e-17  # log(1 + e^-40) ~ 4e-18: not rounded to 0 by 1 + tiny
    np.testing.assert_allclose(nn.sigmoid(-z), 1 - nn.sigmoid(z), atol=1e-16)


# ----------------------------------------------------------------------
# Initialisation
# ----------------------------------------------------------------------


def test_init_is_seeded_and_has_the_stated_variance():
    a = nn.init_mlp([200, 300, 300, 1], rng=5)
    b = nn.init_mlp([200, 300, 300, 1], rng=np.random.default_rng(5))
    assert all(np.array_equal(p, q) for p, q in zip(a.params(), b.params()))
    assert not np.array_equal(a.weights[0], nn.init_mlp([200, 300, 300, 1], rng=6).weights[0])
    # He: variance 2 / n_in (ReLU layers); Glorot uniform: variance 2 / (n_in + n_out) (identity output)
    assert a.weights[0].var() == pytest.approx(2 / 200, rel=0.03)
    assert a.weights[1].var() == pytest.approx(2 / 300, rel=0.03)
    assert a.weights[2].var() == pytest.approx(2 / 301, rel=0.3)  # only 300 numbers
    glorot = nn.init_mlp([200, 300, 1], init="glorot", rng=0)
    assert np.abs(glorot.weights[0]).max() <= np.sqrt(6 / 500)
    assert glorot.weights[0].var() == pytest.approx(2 / 500, rel=0.03)
    assert all(np.all(b == 0) for b in a.biases)
    assert a.activations == ("relu", "relu", "identity")


def test_he_init_keeps_relu_activations_from_vanishing():
    net = nn.init_mlp([100] + [100] * 10 + [1], rng=0)
    X = np.random.default_rng(1).normal(size=(500, 100))
    out, cache = nn.forward(net, X)
    second_moments = [float(np.mean(a**2)) for a in cache.a[1:-1]]
    # E[a^2] stays near E[x^2] = 1 (it would shrink by 2x per layer with variance 1 / n_in)
    assert 0.4 < min(second_moments) and max(second_moments) < 2.5


# ----------------------------------------------------------------------
# Optimisers follow their update formulas
# ----------------------------------------------------------------------


def one_param_net(w: float) -> nn.MLP:
    return nn.MLP([[[w]]], [[0.0]], ["identity"])


def grads_of(g: float) -> nn.Gradients:
    return nn.Gradients([np.array([[g]])], [np.array([0.0])])


def test_sgd_momentum_closed_form():
    # Constant gradient g: v_k = g (1 - mu^k) / (1 - mu), w_k = w_0 - lr sum_j v_j.
    opt = nn.SGD(lr=0.1, momentum=0.5)
    net = one_param_net(1.0)
    state = nn.init_optimizer(opt, net)
    for _ in range(5):
        nn.optimizer_step(net, grads_of(2.0), opt, state)
    v = [2.0 * (1 - 0.5**k) / 0.5 for k in range(1, 6)]
    assert net.weights[0][0, 0] == pytest.approx(1.0 - 0.1 * sum(v), rel=1e-14)
    assert state.t == 5


def test_adam_matches_a_scalar_reference_implementation():
    opt = nn.Adam(lr=0.01)
    net = one_param_net(0.3)
    state = nn.init_optimizer(opt, net)
    gs = [0.5, -1.0, 2.0, 0.1, -0.3]
    w, m, v = 0.3, 0.0, 0.0
    for t, g in enumerate(gs, start=1):
        nn.optimizer_step(net, grads_of(g), opt, state)
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        w -= 0.01 * (m / (1 - 0.9**t)) / (math.sqrt(v / (1 - 0.999**t)) + 1e-8)
        assert net.weights[0][0, 0] == pytest.approx(w, rel=1e-13)


def test_adam_first_step_has_size_lr_whatever_the_gradient_scale():
    for scale in (1e-4, 1.0, 1e4):
        opt = nn.Adam(lr=0.01)
        net = one_param_net(0.0)
        nn.optimizer_step(net, grads_of(-scale), opt, nn.init_optimizer(opt, net))
        assert net.weights[0][0, 0] == pytest.approx(0.01, rel=1e-3)


# ----------------------------------------------------------------------
# Training
# ----------------------------------------------------------------------


def test_full_batch_gradient_descent_converges_to_least_squares():
    # A linear network trained to convergence equals the closed-form least-squares solution.
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(50, 3))
    y = X @ np.array([1.0, -2.0, 0.5]) + 0.3 + 0.1 * rng.normal(size=50)
    net = nn.init_mlp([3, 1], rng=0)
    res = nn.fit(net, X, y, epochs=3000, batch_size=50, optimizer=nn.SGD(lr=0.5), rng=0, progress=False)
    A = np.column_stack([X, np.ones(50)])
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    np.testing.assert_allclose(res.net.weights[0].ravel(), coef[:3], atol=1e-10)
    np.testing.assert_allclose(res.net.biases[0], coef[3:], atol=1e-10)


def test_sigmoid_fit_by_gradient_descent_recovers_the_weight():
    # The lecture's nonlinear least squares: y = 1 / (1 + exp(-w x)), noiseless, w = 2.5.
    x = np.linspace(-3, 3, 61).reshape(-1, 1)
    y = nn.sigmoid(2.5 * x)
    net = nn.MLP([[[0.1]]], [[0.0]], ["sigmoid"])
    res = nn.fit(net, x, y, epochs=2000, batch_size=61, optimizer=nn.Adam(lr=0.05), rng=0, progress=False)
    assert res.net.weights[0][0, 0] == pytest.approx(2.5, abs=1e-4)
    assert abs(res.net.biases[0][0]) < 1e-4


def test_mlp_fits_the_lecture_function():
    # y = x^3 + 0.5 sin(10 x) on [-1.5, 1.5], N = 1000, three hidden layers of 64 ReLUs,
    # batch 32. Adam(1e-3), 3000 updates, seed 0: MSE 0.0050 (the data's variance is 1.96);
    # the lecture's SGD budget (10000 updates) is exercised in the chapter.
    x = np.linspace(-1.5, 1.5, 1000).reshape(-1, 1)
    y = x**3 + 0.5 * np.sin(10 * x)
    net = nn.init_mlp([1, 64, 64, 64, 1], rng=0)
    res = nn.fit(net, x, y, iterations=3000, batch_size=32, optimizer=nn.Adam(1e-3), rng=0, progress=False)
    mse = nn.mse_loss(nn.predict(res.net, x), y)[0]
    assert mse < 0.01
    assert mse < 0.005 * y.var()
    # A straight line (the best linear fit) is far worse: the network really learned the wiggles.
    A = np.column_stack([x, np.ones_like(x)])
    line_mse = np.mean((A @ np.linalg.lstsq(A, y, rcond=None)[0] - y) ** 2)
    assert mse < line_mse / 20


def test_fit_is_reproducible_and_leaves_the_input_network_alone():
    X, y = toy_batch(2, 1, n=40)
    net = nn.init_mlp([2, 8, 1], rng=0)
    before = [p.copy() for p in net.params()]
    r1 = nn.fit(net, X, y, iterations=50, batch_size=8, optimizer=nn.Adam(1e-2), rng=7, progress=False)
    r2 = nn.fit(net, X, y, iterations=50, batch_size=8, optimizer=nn.Adam(1e-2), rng=7, progress=False)
    assert all(np.array_equal(p, q) for p, q in zip(net.params(), before))
    assert all(np.array_equal(p, q) for p, q in zip(r1.net.params(), r2.net.params()))
    assert np.array_equal(r1.losses, r2.losses)
    r3 = nn.fit(net, X, y, iterations=50, batch_size=8, optimizer=nn.Adam(1e-2), rng=8, progress=False)
    assert not np.array_equal(r1.losses, r3.losses)
    with pytest.raises(ValueError):
        r1.losses[0] = 0.0  # frozen history


def test_fit_in_two_chunks_equals_fit_in_one():
    X, y = toy_batch(2, 1, n=40)
    net = nn.init_mlp([2, 8, 1], rng=0)
    opt = nn.Adam(1e-2)
    whole = nn.fit(net, X, y, iterations=60, batch_size=8, optimizer=opt, rng=np.random.default_rng(3), progress=False)
    rng = np.random.default_rng(3)
    first = nn.fit(net, X, y, iterations=25, batch_size=8, optimizer=opt, rng=rng, progress=False)
    second = nn.fit(
        first.net,
        X,
        y,
        iterations=35,
        batch_size=8,
        optimizer=opt,
        rng=rng,
        state=first.optimizer_state,
        progress=False,
    )
    assert all(np.array_equal(p, q) for p, q in zip(whole.net.params(), second.net.params()))
    assert second.optimizer_state.t == 60 and first.optimizer_state.t == 25


def test_one_full_batch_epoch_is_one_gradient_step():
    X, y = toy_batch(3, 2, n=20)
    net = nn.init_mlp([3, 6, 2], rng=0)
    res = nn.fit(net, X, y, epochs=1, batch_size=20, optimizer=nn.SGD(lr=0.1), rng=0, progress=False)
    _, g = nn.loss_and_gradients(net, X, y)
    for p, dp, q in zip(net.params(), g.params(), res.net.params()):
        np.testing.assert_allclose(q, p - 0.1 * dp, rtol=1e-12, atol=1e-15)


def test_epochs_visit_every_sample_once():
    # With batch_size 1 and lr tiny, an epoch of SGD moves the weights by -lr * sum of per-sample gradients
    # (to first order), which is -lr * N * the full-batch gradient.
    X, y = toy_batch(1, 1, n=10)
    net = nn.MLP([[[0.5]]], [[0.0]], ["identity"])
    res = nn.fit(net, X, y, epochs=1, batch_size=1, optimizer=nn.SGD(lr=1e-7), rng=0, progress=False)
    _, g = nn.loss_and_gradients(net, X, y)
    step = (res.net.weights[0] - net.weights[0]) / 1e-7
    np.testing.assert_allclose(step, -10 * g.weights[0], rtol=1e-5)
    assert res.iterations == 10 and res.losses.shape == (10,)
    assert nn.fit(net, X, y, epochs=2, batch_size=3, rng=0, progress=False).iterations == 8  # ceil(10 / 3) per epoch


def test_eval_losses_are_the_full_data_losses_before_and_after():
    X, y = toy_batch(2, 1, n=30)
    net = nn.init_mlp([2, 8, 1], rng=0)
    res = nn.fit(net, X, y, iterations=45, batch_size=5, optimizer=nn.Adam(1e-2), rng=0, eval_every=10, progress=False)
    assert res.eval_steps.tolist() == [0, 10, 20, 30, 40, 45]
    assert res.eval_losses[0] == pytest.approx(nn.mse_loss(nn.predict(net, X), y)[0], rel=1e-14)
    assert res.eval_losses[-1] == pytest.approx(nn.mse_loss(nn.predict(res.net, X), y)[0], rel=1e-14)
    assert res.eval_losses[-1] < res.eval_losses[0]


def test_fit_with_progress_bar_gives_the_same_result():
    X, y = toy_batch(2, 1, n=30)
    net = nn.init_mlp([2, 4, 1], rng=0)
    quiet = nn.fit(net, X, y, iterations=20, batch_size=4, rng=0, progress=False)
    loud = nn.fit(net, X, y, iterations=20, batch_size=4, rng=0, progress=True)
    assert np.array_equal(quiet.losses, loud.losses)


# ----------------------------------------------------------------------
# Save and load
# ----------------------------------------------------------------------


def test_save_load_round_trip_is_exact(tmp_path):
    net = nn.init_mlp([3, 7, 5, 2], hidden="softplus", output="sigmoid", rng=4)
    net.biases[1][:] = np.random.default_rng(0).normal(size=5) / 3
    written = nn.save(net, tmp_path / "net")
    assert written == tmp_path / "net.npz" and written.exists()
    back = nn.load(written)
    assert back.activations == net.activations and back.sizes == net.sizes
    assert all(np.array_equal(p, q) and q.dtype == np.float64 for p, q in zip(net.params(), back.params()))
    X = np.random.default_rng(1).normal(size=(4, 3))
    assert np.array_equal(nn.predict(net, X), nn.predict(back, X))
    assert nn.save(net, tmp_path / "other.npz") == tmp_path / "other.npz"


def test_load_rejects_a_foreign_npz(tmp_path):
    np.savez(tmp_path / "x.npz", W0=np.zeros((1, 1)))
    with pytest.raises(ValueError, match="not written by rlcourse.nn.save"):
        nn.load(tmp_path / "x.npz")


def test_copy_is_independent():
    net = nn.init_mlp([2, 3, 1], rng=0)
    twin = net.copy()
    twin.weights[0][0, 0] += 1
    assert twin.weights[0][0, 0] != net.weights[0][0, 0]


# ----------------------------------------------------------------------
# Bad input: one test per error path
# ----------------------------------------------------------------------


def test_wrong_input_dimension_is_named():
    net = nn.init_mlp([3, 4, 1], rng=0)
    with pytest.raises(ValueError, match="X has 2 features per row but the network expects 3"):
        nn.predict(net, np.zeros((5, 2)))
    with pytest.raises(ValueError, match="X has 2 features per row"):
        nn.forward(net, np.zeros((5, 2)))
    with pytest.raises(ValueError, match="X has 2 features per row"):
        nn.fit(net, np.zeros((5, 2)), np.zeros(5), iterations=1, rng=0, progress=False)


def test_one_dimensional_input_gets_a_reshape_hint():
    net = nn.init_mlp([1, 4, 1], rng=0)
    with pytest.raises(ValueError, match=r"2-D array.*reshape\(-1, 1\)"):
        nn.predict(net, np.zeros(5))


def test_wrong_target_shape():
    net = nn.init_mlp([1, 4, 2], rng=0)
    with pytest.raises(ValueError, match=r"y must have shape \(5, 2\)"):
        nn.fit(net, np.zeros((5, 1)), np.zeros(5), iterations=1, rng=0, progress=False)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_are_rejected(bad):
    net = nn.init_mlp([1, 4, 1], rng=0)
    X = np.zeros((5, 1))
    X[3, 0] = bad
    with pytest.raises(ValueError, match=r"X contains non-finite values \(first at index \(3, 0\)\)"):
        nn.fit(net, X, np.zeros(5), iterations=1, rng=0, progress=False)
    with pytest.raises(ValueError, match="X contains non-finite"):
        nn.predict(net, X)


def test_non_finite_targets_are_rejected():
    net = nn.init_mlp([1, 4, 1], rng=0)
    y = np.zeros(5)
    y[1] = np.nan
    with pytest.raises(ValueError, match="y contains non-finite"):
        nn.fit(net, np.zeros((5, 1)), y, iterations=1, rng=0, progress=False)


def test_unknown_activation_is_named():
    with pytest.raises(ValueError, match=r"unknown hidden activation 'tanhh'; choose one of 'identity', 'relu'"):
        nn.init_mlp([1, 4, 1], hidden="tanhh", rng=0)
    with pytest.raises(ValueError, match="unknown output activation 'softmax'"):
        nn.init_mlp([1, 4, 1], output="softmax", rng=0)
    with pytest.raises(ValueError, match="unknown activation of layer 0 'elu'"):
        nn.MLP([np.zeros((1, 1))], [np.zeros(1)], ["elu"])
    with pytest.raises(ValueError, match="unknown activation 'elu'"):
        nn.activation("elu", np.zeros(2))


def test_unknown_loss_and_init_are_named():
    net = nn.init_mlp([1, 4, 1], rng=0)
    with pytest.raises(ValueError, match="unknown loss 'l1'"):
        nn.fit(net, np.zeros((5, 1)), np.zeros(5), iterations=1, loss="l1", rng=0, progress=False)
    with pytest.raises(ValueError, match="unknown init 'xavier'"):
        nn.init_mlp([1, 4, 1], init="xavier", rng=0)


@pytest.mark.parametrize("batch_size,error", [(0, ValueError), (-3, ValueError), (2.5, ValueError), (True, ValueError)])
def test_bad_batch_size(batch_size, error):
    net = nn.init_mlp([1, 4, 1], rng=0)
    with pytest.raises(error, match=f"batch_size must be an integer >= 1; got {batch_size!r}"):
        nn.fit(net, np.zeros((5, 1)), np.zeros(5), iterations=1, batch_size=batch_size, rng=0, progress=False)


def test_iterations_xor_epochs():
    net = nn.init_mlp([1, 4, 1], rng=0)
    args = (net, np.zeros((5, 1)), np.zeros(5))
    with pytest.raises(ValueError, match="exactly one of iterations= and epochs="):
        nn.fit(*args, rng=0, progress=False)
    with pytest.raises(ValueError, match="exactly one of iterations= and epochs="):
        nn.fit(*args, iterations=2, epochs=2, rng=0, progress=False)
    with pytest.raises(ValueError, match="iterations must be an integer >= 1"):
        nn.fit(*args, iterations=0, rng=0, progress=False)
    with pytest.raises(ValueError, match="eval_every must be an integer >= 1"):
        nn.fit(*args, iterations=2, eval_every=0, rng=0, progress=False)


def test_empty_data_is_rejected():
    net = nn.init_mlp([1, 4, 1], rng=0)
    with pytest.raises(ValueError, match="X has no rows"):
        nn.fit(net, np.zeros((0, 1)), np.zeros(0), iterations=1, rng=0, progress=False)


def test_bad_rng_and_sizes():
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator or a non-negative int seed .*; got 1.5"):
        nn.init_mlp([1, 4, 1], rng=1.5)
    with pytest.raises(ValueError, match=r"sizes\[1\] must be an integer >= 1"):
        nn.init_mlp([1, 0, 1], rng=0)
    with pytest.raises(ValueError, match="sizes needs an input and an output width"):
        nn.init_mlp([3], rng=0)


def test_inconsistent_layers_are_named():
    with pytest.raises(ValueError, match=r"weights\[1\] has 3 inputs but layer 0 has 4 outputs"):
        nn.MLP([np.zeros((2, 4)), np.zeros((3, 1))], [np.zeros(4), np.zeros(1)], ["relu", "identity"])
    with pytest.raises(ValueError, match=r"biases\[0\] must have shape \(4,\)"):
        nn.MLP([np.zeros((2, 4))], [np.zeros(3)], ["relu"])
    with pytest.raises(ValueError, match="one bias vector and one activation per layer"):
        nn.MLP([np.zeros((2, 4))], [np.zeros(4)], ["relu", "relu"])
    with pytest.raises(ValueError, match="layer 0 has non-finite weights"):
        nn.MLP([np.full((1, 1), np.nan)], [np.zeros(1)], ["relu"])


def test_bad_optimiser_settings():
    with pytest.raises(ValueError, match="lr must be a positive number"):
        nn.SGD(lr=0)
    with pytest.raises(ValueError, match="momentum must be in"):
        nn.SGD(momentum=1.0)
    with pytest.raises(ValueError, match="beta2 must be in"):
        nn.Adam(beta2=1.0)
    with pytest.raises(TypeError, match=r"optimizer must be SGD\(...\) or Adam\(...\)"):
        nn.fit(
            nn.init_mlp([1, 2, 1], rng=0),
            np.zeros((3, 1)),
            np.zeros(3),
            iterations=1,
            optimizer="adam",
            rng=0,
            progress=False,
        )
    net = nn.init_mlp([1, 2, 1], rng=0)
    other = nn.init_mlp([1, 3, 1], rng=0)
    opt = nn.SGD()
    with pytest.raises(ValueError, match="optimiser state does not match the network"):
        nn.optimizer_step(net, nn.loss_and_gradients(net, [[0.0]], [0.0])[1], opt, nn.init_optimizer(opt, other))


def test_loss_shape_mismatch_and_bad_delta():
    with pytest.raises(ValueError, match=r"same shape; got \(3,\) and \(2,\)"):
        nn.mse_loss(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="delta must be positive"):
        nn.huber_loss(np.zeros(3), np.zeros(3), delta=0)
    net = nn.init_mlp([1, 2, 1], rng=0)
    _, cache = nn.forward(net, np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"grad_output must have the output's shape \(3, 1\)"):
        nn.backward(net, cache, np.zeros((2, 1)))


def test_divergence_is_detected_and_reported():
    # Full-batch gradient descent on a line with step 2.0 > 2 / L overshoots and blows up.
    X = np.linspace(-3, 3, 30).reshape(-1, 1)
    net = nn.MLP([[[0.0]]], [[0.0]], ["identity"])
    with pytest.warns(
        nn.DivergenceWarning, match=r"training diverged.*at step \d+ \(try a smaller learning rate than 2.0\)"
    ):
        res = nn.fit(net, X, 3 * X, epochs=2000, batch_size=30, optimizer=nn.SGD(lr=2.0), rng=0, progress=False)
    assert res.diverged
    first_bad = int(np.argmax(~np.isfinite(res.losses)))
    assert 0 < first_bad < 2000 and np.all(np.isnan(res.losses[first_bad + 1 :]))
    assert np.all(np.isfinite(res.losses[:first_bad]))
    ok = nn.fit(net, X, 3 * X, epochs=50, batch_size=30, optimizer=nn.SGD(lr=0.1), rng=0, progress=False)
    assert not ok.diverged
