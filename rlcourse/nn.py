r"""A small multilayer perceptron in numpy, with backpropagation written out.

Everything a deep-learning framework hides is here in a few hundred lines:
dense layers, four activations, two losses, the chain rule applied layer
by layer, two optimisers and a mini-batch training loop.

Conventions
-----------
A network with ``L`` dense layers maps a batch ``X`` of shape
``(N, n_in)`` (one sample per row) to ``(N, n_out)``:

.. math::

    a_0 = X, \qquad z_l = a_{l-1} W_l + b_l, \qquad a_l = f_l(z_l),
    \qquad l = 1, \dots, L,

with ``W_l`` of shape ``(n_{l-1}, n_l)`` and ``b_l`` of shape ``(n_l,)``.
Backpropagation runs the same recursion backwards, starting from the
gradient of the loss with respect to the output :math:`a_L`:

.. math::

    \frac{\partial \ell}{\partial z_l} = \frac{\partial \ell}{\partial a_l} \odot f_l'(z_l), \quad
    \frac{\partial \ell}{\partial W_l} = a_{l-1}^\top \frac{\partial \ell}{\partial z_l}, \quad
    \frac{\partial \ell}{\partial b_l} = \sum_{\text{rows}} \frac{\partial \ell}{\partial z_l}, \quad
    \frac{\partial \ell}{\partial a_{l-1}} = \frac{\partial \ell}{\partial z_l} W_l^\top.

=====================================  =====================================================
step                                   function
=====================================  =====================================================
random weights (He or Glorot)          :func:`init_mlp`
forward pass, caching for backprop     :func:`forward` (returns a :class:`Cache`)
backward pass                          :func:`backward` (returns :class:`Gradients`)
loss value and its gradient            :func:`mse_loss`, :func:`huber_loss`
all of the above for one batch         :func:`loss_and_gradients`
central finite differences             :func:`numerical_gradients`
one optimiser step                     :func:`optimizer_step` with :class:`SGD` or :class:`Adam`
mini-batch training                    :func:`fit`
weights to and from ``.npz``           :func:`save`, :func:`load`
=====================================  =====================================================

**Which results are the same bits on every machine.**  The activations,
losses and optimiser steps are elementwise and give the same bits
everywhere (except ``tanh``, whose numpy SIMD loop differs between CPUs).
The forward and backward passes are matrix products (``@``, BLAS), and
BLAS rounds differently on each CPU (SIMD width, FMA, kernel family): the
weights that :func:`fit` returns agree between machines only up to
rounding.  Measured with OpenBLAS's Haswell and Prescott kernels (FMA and
none): after the book's training runs the weights differ in their last
bits and the losses agree to far more than the three significant digits
the chapters print.  Print a network's results to the precision they
deserve, not to the last digit.

Everything is float64 and vectorised over the batch.  For the small
networks of this course (64 units, batches of 32) the time per step is
dominated by numpy's per-call overhead, not by arithmetic, so float32
would not make training noticeably faster (``benchmarks/nn_dqn.py``
measures it) and float64 keeps the finite-difference checks tight.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Literal

import numpy as np

from rlcourse._checks import check_count, check_generator
from rlcourse._results import progress_bar

__all__ = [
    "ACTIVATIONS",
    "LOSSES",
    "MLP",
    "SGD",
    "Adam",
    "Cache",
    "DivergenceWarning",
    "FitResult",
    "Gradients",
    "OptimizerState",
    "activation",
    "activation_derivative",
    "backward",
    "fit",
    "forward",
    "huber_loss",
    "init_mlp",
    "init_optimizer",
    "load",
    "loss_and_gradients",
    "mse_loss",
    "numerical_gradients",
    "optimizer_step",
    "predict",
    "relu",
    "save",
    "sigmoid",
    "softplus",
]

ACTIVATIONS = ("identity", "relu", "sigmoid", "softplus")
"""Names accepted wherever an activation is asked for."""

LOSSES = ("mse", "huber")
"""Names accepted wherever a loss is asked for."""

_FORMAT = "rlcourse.nn.MLP/1"  # stored in every .npz written by save()


class DivergenceWarning(RuntimeWarning):
    """Training stopped because the loss became infinite or NaN (the learning rate is too large)."""


# ----------------------------------------------------------------------
# Activations
# ----------------------------------------------------------------------


def relu(z: np.ndarray) -> np.ndarray:
    """Rectified linear unit, ``max(0, z)`` elementwise."""
    return np.maximum(z, 0.0)


def sigmoid(z: np.ndarray) -> np.ndarray:
    r"""Logistic function :math:`1 / (1 + e^{-z})`, without overflow.

    The textbook formula overflows in ``exp(-z)`` for large negative
    ``z``; written with :math:`e^{-|z|} \le 1` it never does.

    Examples
    --------
    >>> sigmoid(np.array([-1000.0, 0.0, 1000.0])).tolist()
    [0.0, 0.5, 1.0]
    """
    e = np.exp(-np.abs(z))
    return np.where(z >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


def softplus(z: np.ndarray) -> np.ndarray:
    r"""Softplus :math:`\log(1 + e^{z})`, a smooth ReLU, without overflow.

    Uses :math:`\log(1 + e^z) = \max(z, 0) + \log(1 + e^{-|z|})`.

    Examples
    --------
    >>> np.round(softplus(np.array([-1000.0, 0.0, 1000.0])), 6).tolist()
    [0.0, 0.693147, 1000.0]
    """
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


def _check_activation(name: object, what: str = "activation") -> str:
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown {what} {name!r}; choose one of {', '.join(map(repr, ACTIVATIONS))}")
    return name  # type: ignore[return-value]


def activation(name: str, z: np.ndarray) -> np.ndarray:
    """Apply the activation called ``name`` (one of :data:`ACTIVATIONS`) to ``z``."""
    if name == "relu":
        return relu(z)
    if name == "identity":
        return z
    if name == "sigmoid":
        return sigmoid(z)
    if name == "softplus":
        return softplus(z)
    _check_activation(name)
    raise AssertionError("unreachable")


def activation_derivative(name: str, z: np.ndarray, a: np.ndarray) -> np.ndarray:
    r"""The derivative :math:`f'(z)` elementwise, given ``z`` and ``a = f(z)``.

    ReLU: 1 where ``z > 0`` and 0 elsewhere (the subgradient 0 is taken at
    the kink); sigmoid: :math:`a (1 - a)`; softplus: :math:`\sigma(z)`;
    identity: 1.
    """
    if name == "relu":
        return (z > 0).astype(z.dtype)
    if name == "identity":
        return np.ones_like(z)
    if name == "sigmoid":
        return a * (1.0 - a)
    if name == "softplus":
        return sigmoid(z)
    _check_activation(name)
    raise AssertionError("unreachable")


# ----------------------------------------------------------------------
# Losses: each returns (value, gradient with respect to the prediction)
# ----------------------------------------------------------------------


def _check_pair(pred: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, dtype=float)
    target = np.asarray(target, dtype=float)
    if pred.shape != target.shape:
        raise ValueError(f"prediction and target must have the same shape; got {pred.shape} and {target.shape}")
    if pred.size == 0:
        raise ValueError("cannot compute a loss over an empty batch")
    return pred, target


def mse_loss(pred: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray]:
    r"""Mean squared error and its gradient.

    .. math::

        \ell = \frac{1}{n} \sum_i (p_i - t_i)^2, \qquad
        \frac{\partial \ell}{\partial p_i} = \frac{2}{n} (p_i - t_i),

    the mean over all ``n`` entries (PyTorch's ``MSELoss`` default).

    Examples
    --------
    >>> value, grad = mse_loss(np.array([[1.0], [3.0]]), np.array([[0.0], [0.0]]))
    >>> value, grad.ravel().tolist()
    (5.0, [1.0, 3.0])
    """
    pred, target = _check_pair(pred, target)
    r = pred - target
    return float(np.mean(r * r)), (2.0 / r.size) * r


def huber_loss(pred: np.ndarray, target: np.ndarray, delta: float = 1.0) -> tuple[float, np.ndarray]:
    r"""Huber loss (mean over entries) and its gradient.

    .. math::

        h(r) = \begin{cases} \tfrac12 r^2 & |r| \le \delta \\
        \delta (|r| - \tfrac12 \delta) & |r| > \delta \end{cases},
        \qquad h'(r) = \operatorname{clip}(r, -\delta, \delta),

    with :math:`r = p - t`.  Quadratic near zero, linear in the tails: a
    large error gives a gradient of size at most :math:`\delta`.  With
    ``delta = 1`` this is the error clipping of Mnih et al. (2015).

    Examples
    --------
    >>> value, grad = huber_loss(np.array([0.5, 3.0]), np.array([0.0, 0.0]))
    >>> value, grad.tolist()
    (1.3125, [0.25, 0.5])
    """
    pred, target = _check_pair(pred, target)
    if not delta > 0:
        raise ValueError(f"delta must be positive; got {delta!r}")
    r = pred - target
    abs_r = np.abs(r)
    quadratic = abs_r <= delta
    h = np.where(quadratic, 0.5 * r * r, delta * (abs_r - 0.5 * delta))
    return float(np.mean(h)), np.clip(r, -delta, delta) / r.size


def _loss_fn(loss: str):
    if loss == "mse":
        return mse_loss
    if loss == "huber":
        return huber_loss
    raise ValueError(f"unknown loss {loss!r}; choose one of {', '.join(map(repr, LOSSES))}")


# ----------------------------------------------------------------------
# The network
# ----------------------------------------------------------------------


@dataclass(eq=False)
class MLP:
    """A multilayer perceptron: a list of dense layers and their activations.

    Layer ``l`` computes ``f_l(a @ weights[l] + biases[l])``.  The arrays
    are float64 numpy arrays; training updates them in place, so use
    :meth:`copy` to keep a snapshot (a DQN target network is one).

    All weights and biases live in one contiguous vector,
    :meth:`flat_params`, of which ``weights[l]`` and ``biases[l]`` are
    views.  An optimiser then updates every parameter with a handful of
    numpy calls instead of a handful per array, which for small networks
    is most of the cost of a step.  Change parameters in place
    (``net.weights[0][...] = W``), never by rebinding the list entries.

    Parameters
    ----------
    weights : list of ndarray
        ``weights[l]`` has shape ``(n_in, n_out)`` of layer ``l``.
    biases : list of ndarray
        ``biases[l]`` has shape ``(n_out,)`` of layer ``l``.
    activations : sequence of str
        One name from :data:`ACTIVATIONS` per layer.

    Examples
    --------
    >>> net = init_mlp([2, 8, 1], rng=0)
    >>> net
    MLP(sizes=(2, 8, 1), activations=('relu', 'identity'), n_parameters=33)
    >>> predict(net, np.zeros((3, 2))).shape
    (3, 1)
    """

    weights: list[np.ndarray]
    biases: list[np.ndarray]
    activations: tuple[str, ...]

    def __post_init__(self) -> None:
        self.weights = [np.array(W, dtype=float) for W in self.weights]
        self.biases = [np.array(b, dtype=float) for b in self.biases]
        self.activations = tuple(self.activations)
        L = len(self.weights)
        if L == 0:
            raise ValueError("an MLP needs at least one layer")
        if len(self.biases) != L or len(self.activations) != L:
            raise ValueError(
                f"need one bias vector and one activation per layer: got {L} weight matrices, "
                f"{len(self.biases)} bias vectors and {len(self.activations)} activations"
            )
        for l, (W, b, f) in enumerate(zip(self.weights, self.biases, self.activations)):
            if W.ndim != 2:
                raise ValueError(f"weights[{l}] must be a 2-D array (n_in, n_out); got shape {W.shape}")
            if b.shape != (W.shape[1],):
                raise ValueError(
                    f"biases[{l}] must have shape ({W.shape[1]},) to match weights[{l}] {W.shape}; got {b.shape}"
                )
            if l > 0 and W.shape[0] != self.weights[l - 1].shape[1]:
                raise ValueError(
                    f"weights[{l}] has {W.shape[0]} inputs but layer {l - 1} has {self.weights[l - 1].shape[1]} outputs"
                )
            if not (np.isfinite(W).all() and np.isfinite(b).all()):
                raise ValueError(f"layer {l} has non-finite weights or biases")
            _check_activation(f, f"activation of layer {l}")
        # Copy everything into one flat vector and keep views of it.
        self._flat = np.empty(sum(W.size + b.size for W, b in zip(self.weights, self.biases)))
        offset = 0
        weights, biases = [], []
        for W, b in zip(self.weights, self.biases):
            for src, dst in ((W, weights), (b, biases)):
                view = self._flat[offset : offset + src.size].reshape(src.shape)
                view[...] = src
                dst.append(view)
                offset += src.size
        self.weights, self.biases = weights, biases

    @property
    def sizes(self) -> tuple[int, ...]:
        """Widths ``(n_in, n_1, ..., n_out)``."""
        return (self.weights[0].shape[0], *(W.shape[1] for W in self.weights))

    @property
    def n_inputs(self) -> int:
        return self.weights[0].shape[0]

    @property
    def n_outputs(self) -> int:
        return self.weights[-1].shape[1]

    @property
    def n_parameters(self) -> int:
        return self._flat.size

    def params(self) -> list[np.ndarray]:
        """The parameter arrays (views, not copies) in the order ``W_1, b_1, W_2, b_2, ...``."""
        return [p for W, b in zip(self.weights, self.biases) for p in (W, b)]

    def flat_params(self) -> np.ndarray:
        """All parameters as one vector, in the order of :meth:`params` (the live storage, not a copy)."""
        return self._flat

    def copy(self) -> MLP:
        """An independent deep copy."""
        return MLP([W.copy() for W in self.weights], [b.copy() for b in self.biases], self.activations)

    def __repr__(self) -> str:
        return f"MLP(sizes={self.sizes}, activations={self.activations}, n_parameters={self.n_parameters})"


def init_mlp(
    sizes: Sequence[int],
    *,
    hidden: str = "relu",
    output: str = "identity",
    rng: np.random.Generator | int,
    init: Literal["auto", "he", "glorot"] = "auto",
) -> MLP:
    r"""A randomly initialised MLP with the given layer widths.

    Parameters
    ----------
    sizes : sequence of int
        ``(n_in, n_1, ..., n_out)``: input width, hidden widths, output width.
        ``[1, 64, 64, 64, 1]`` is the lecture's network with three hidden layers.
    hidden, output : str
        Activation of the hidden layers and of the output layer
        (:data:`ACTIVATIONS`).  Regression and Q-values use an ``identity``
        output.
    rng : numpy.random.Generator or int
        Source of randomness, or a seed.  The global ``np.random`` is never used.
    init : {"auto", "he", "glorot"}
        ``"he"``: weights normal with variance :math:`2 / n_\text{in}` (He et
        al., 2015; keeps the variance of ReLU activations constant from
        layer to layer).  ``"glorot"``: uniform on :math:`\pm\sqrt{6 /
        (n_\text{in} + n_\text{out})}` (Glorot & Bengio, 2010; for sigmoid
        and identity units).  ``"auto"`` uses He for ReLU and softplus
        layers and Glorot otherwise.  Biases start at zero.

    Examples
    --------
    >>> net = init_mlp([1, 64, 64, 64, 1], rng=0)
    >>> net.sizes, net.n_parameters
    ((1, 64, 64, 64, 1), 8513)
    >>> bool(np.array_equal(net.weights[0], init_mlp([1, 64, 64, 64, 1], rng=0).weights[0]))
    True
    """
    sizes = tuple(sizes)
    if len(sizes) < 2:
        raise ValueError(f"sizes needs an input and an output width, e.g. [1, 64, 1]; got {sizes!r}")
    for i, n in enumerate(sizes):
        check_count(n, f"sizes[{i}]")
    _check_activation(hidden, "hidden activation")
    _check_activation(output, "output activation")
    if init not in ("auto", "he", "glorot"):
        raise ValueError(f"unknown init {init!r}; choose 'auto', 'he' or 'glorot'")
    rng = check_generator(rng)
    L = len(sizes) - 1
    acts = tuple([hidden] * (L - 1) + [output])
    weights, biases = [], []
    for n_in, n_out, f in zip(sizes[:-1], sizes[1:], acts):
        scheme = init if init != "auto" else ("he" if f in ("relu", "softplus") else "glorot")
        if scheme == "he":
            W = rng.normal(0.0, np.sqrt(2.0 / n_in), size=(n_in, n_out))
        else:
            limit = np.sqrt(6.0 / (n_in + n_out))
            W = rng.uniform(-limit, limit, size=(n_in, n_out))
        weights.append(W)
        biases.append(np.zeros(n_out))
    return MLP(weights, biases, acts)


def _check_inputs(net: MLP, X: np.ndarray, name: str = "X") -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        hint = f" (for one feature use {name}.reshape(-1, 1))" if X.ndim == 1 and net.n_inputs == 1 else ""
        raise ValueError(f"{name} must be a 2-D array (n_samples, {net.n_inputs}); got shape {X.shape}{hint}")
    if X.shape[1] != net.n_inputs:
        raise ValueError(f"{name} has {X.shape[1]} features per row but the network expects {net.n_inputs}")
    return X


def _check_finite(a: np.ndarray, name: str) -> None:
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"{name} contains non-finite values (first at index {tuple(bad.tolist())})")


def _check_targets(net: MLP, X: np.ndarray, y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim == 1 and net.n_outputs == 1:
        y = y.reshape(-1, 1)
    if y.shape != (X.shape[0], net.n_outputs):
        raise ValueError(f"y must have shape ({X.shape[0]}, {net.n_outputs}) to match X and the network; got {y.shape}")
    return y


@dataclass(frozen=True, eq=False)
class Cache:
    """What :func:`forward` keeps for :func:`backward`.

    Attributes
    ----------
    a : list of ndarray
        ``a[0]`` is the input batch and ``a[l]`` the output of layer ``l``
        (so ``a[-1]`` is the network's output).
    z : list of ndarray
        ``z[l - 1]`` is the pre-activation of layer ``l``.
    """

    a: list[np.ndarray]
    z: list[np.ndarray]


@dataclass(frozen=True, eq=False)
class Gradients:
    """Gradients of a loss, laid out like the :class:`MLP` they belong to."""

    weights: list[np.ndarray]
    biases: list[np.ndarray]

    def params(self) -> list[np.ndarray]:
        """The arrays in the order of :meth:`MLP.params`."""
        return [p for W, b in zip(self.weights, self.biases) for p in (W, b)]

    def flat(self) -> np.ndarray:
        """All gradients as one vector, in the order of :meth:`MLP.flat_params`."""
        return np.concatenate([p.ravel() for p in self.params()])


def forward(net: MLP, X: np.ndarray) -> tuple[np.ndarray, Cache]:
    """Forward pass; returns the output ``(N, n_out)`` and the cache for :func:`backward`.

    Only the shape of ``X`` is checked here (this is the inner loop of
    training); :func:`predict` and :func:`fit` also reject non-finite data.
    """
    X = _check_inputs(net, X)
    a, zs = [X], []
    for W, b, f in zip(net.weights, net.biases, net.activations):
        z = a[-1] @ W + b
        zs.append(z)
        a.append(activation(f, z))
    return a[-1], Cache(a, zs)


def predict(net: MLP, X: np.ndarray) -> np.ndarray:
    """The network's output for a batch ``X`` of shape ``(N, n_in)``.

    Examples
    --------
    >>> net = MLP([[[2.0]]], [[1.0]], ["identity"])      # y = 2 x + 1
    >>> predict(net, [[0.0], [3.0]]).tolist()
    [[1.0], [7.0]]
    """
    X = _check_inputs(net, X)
    _check_finite(X, "X")
    return forward(net, X)[0]


def backward(net: MLP, cache: Cache, grad_output: np.ndarray) -> Gradients:
    r"""Backpropagation: gradients of a loss with respect to every weight and bias.

    Parameters
    ----------
    net : MLP
        The network :func:`forward` was called with.
    cache : Cache
        What :func:`forward` returned.
    grad_output : ndarray, shape (N, n_out)
        :math:`\partial \ell / \partial a_L`, the gradient of the loss with
        respect to the network's output (the second value returned by
        :func:`mse_loss` or :func:`huber_loss`).

    Returns
    -------
    Gradients
        ``weights[l]`` and ``biases[l]`` have the shapes of the layer's
        parameters.

    Examples
    --------
    For ``y = w x`` and the loss ``(w x - t)^2`` the gradient is ``2 (w x - t) x``:

    >>> net = MLP([[[3.0]]], [[0.0]], ["identity"])
    >>> out, cache = forward(net, np.array([[2.0]]))
    >>> _, g = mse_loss(out, np.array([[1.0]]))
    >>> backward(net, cache, g).weights[0].tolist()      # 2 * (6 - 1) * 2
    [[20.0]]
    """
    delta = np.asarray(grad_output, dtype=float)
    if delta.shape != cache.a[-1].shape:
        raise ValueError(f"grad_output must have the output's shape {cache.a[-1].shape}; got {delta.shape}")
    L = len(net.weights)
    grad_W: list[np.ndarray] = [None] * L  # type: ignore[list-item]
    grad_b: list[np.ndarray] = [None] * L  # type: ignore[list-item]
    for l in reversed(range(L)):
        f = net.activations[l]
        if f == "relu":  # dl/dz = dl/da * f'(z); for ReLU f'(z) is the mask z > 0
            delta = delta * (cache.z[l] > 0)
        elif f != "identity":
            delta = delta * activation_derivative(f, cache.z[l], cache.a[l + 1])
        grad_W[l] = cache.a[l].T @ delta  # dl/dW = a_prev^T dl/dz
        grad_b[l] = delta.sum(axis=0)  # dl/db = sum over the batch
        if l > 0:
            delta = delta @ net.weights[l].T  # dl/da_prev = dl/dz W^T
    return Gradients(grad_W, grad_b)


def loss_and_gradients(net: MLP, X: np.ndarray, y: np.ndarray, loss: str = "mse") -> tuple[float, Gradients]:
    """Loss of ``net`` on the batch ``(X, y)`` and its gradients (forward, loss, backward).

    Examples
    --------
    >>> net = init_mlp([1, 4, 1], rng=0)
    >>> value, grads = loss_and_gradients(net, [[0.5], [1.0]], [1.0, 2.0])
    >>> [g.shape for g in grads.params()]
    [(1, 4), (4,), (4, 1), (1,)]
    """
    loss_fn = _loss_fn(loss)
    X = _check_inputs(net, X)
    _check_finite(X, "X")
    y = _check_targets(net, X, y)
    _check_finite(y, "y")
    out, cache = forward(net, X)
    value, grad_out = loss_fn(out, y)
    return value, backward(net, cache, grad_out)


def numerical_gradients(net: MLP, X: np.ndarray, y: np.ndarray, loss: str = "mse", eps: float = 1e-6) -> Gradients:
    r"""Gradients by central finite differences, to check :func:`backward`.

    Each parameter :math:`\theta_j` in turn is moved by :math:`\pm\varepsilon`:
    :math:`\partial \ell / \partial \theta_j \approx (\ell(\theta + \varepsilon e_j)
    - \ell(\theta - \varepsilon e_j)) / 2 \varepsilon`, with an error of order
    :math:`\varepsilon^2`.  Slow (two forward passes per parameter): for tests and
    small examples only.

    Examples
    --------
    >>> net = init_mlp([2, 3, 1], hidden="softplus", rng=0)
    >>> X, y = np.array([[0.1, -0.2], [0.3, 0.4]]), np.array([1.0, -1.0])
    >>> exact = loss_and_gradients(net, X, y)[1].params()
    >>> approx = numerical_gradients(net, X, y).params()
    >>> bool(max(np.abs(e - a).max() for e, a in zip(exact, approx)) < 1e-8)
    True
    """
    loss_fn = _loss_fn(loss)
    X = _check_inputs(net, X)
    y = _check_targets(net, X, y)
    work = net.copy()
    grads = []
    for p in work.params():
        g = np.zeros_like(p)
        for j in np.ndindex(p.shape):
            saved = p[j]
            p[j] = saved + eps
            plus = loss_fn(forward(work, X)[0], y)[0]
            p[j] = saved - eps
            minus = loss_fn(forward(work, X)[0], y)[0]
            p[j] = saved
            g[j] = (plus - minus) / (2 * eps)
        grads.append(g)
    return Gradients(grads[0::2], grads[1::2])


# ----------------------------------------------------------------------
# Optimisers: frozen hyperparameters + a small mutable state
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class SGD:
    r"""Stochastic gradient descent, optionally with (heavy-ball) momentum.

    :math:`v \leftarrow \mu v + g, \quad \theta \leftarrow \theta - \eta v`
    (PyTorch's convention); with ``momentum = 0`` this is plain
    :math:`\theta \leftarrow \theta - \eta g`.
    """

    lr: float = 1e-3
    """Learning rate (step size) :math:`\\eta`; the cost lecture calls it gamma."""
    momentum: float = 0.0
    """Momentum :math:`\\mu \\in [0, 1)`."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be a positive number; got {self.lr!r}")
        if not 0 <= self.momentum < 1:
            raise ValueError(f"momentum must be in [0, 1); got {self.momentum!r}")


@dataclass(frozen=True)
class Adam:
    r"""Adam (Kingma & Ba, 2015): steps scaled by running moments of the gradient.

    .. math::

        m \leftarrow \beta_1 m + (1 - \beta_1) g, \quad
        v \leftarrow \beta_2 v + (1 - \beta_2) g^2, \quad
        \theta \leftarrow \theta - \eta \frac{m / (1 - \beta_1^t)}{\sqrt{v / (1 - \beta_2^t)} + \epsilon}.
    """

    lr: float = 1e-3
    """Learning rate :math:`\\eta`."""
    beta1: float = 0.9
    """Decay of the first-moment (mean) estimate."""
    beta2: float = 0.999
    """Decay of the second-moment (uncentred variance) estimate."""
    eps: float = 1e-8
    """Added to the denominator to avoid division by zero."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be a positive number; got {self.lr!r}")
        for name in ("beta1", "beta2"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"{name} must be in [0, 1); got {getattr(self, name)!r}")
        if not self.eps > 0:
            raise ValueError(f"eps must be positive; got {self.eps!r}")


@dataclass(eq=False)
class OptimizerState:
    """Mutable state of an optimiser: the step count and the moment buffers.

    ``m`` holds SGD's velocity or Adam's first moment, ``v`` Adam's second
    moment (None for SGD), each a vector laid out like
    :meth:`MLP.flat_params`.
    """

    t: int
    m: np.ndarray
    v: np.ndarray | None = None

    def copy(self) -> OptimizerState:
        return copy.deepcopy(self)


def init_optimizer(optimizer: SGD | Adam, net: MLP) -> OptimizerState:
    """Fresh (zero) optimiser state for ``net``."""
    if not isinstance(optimizer, (SGD, Adam)):
        raise TypeError(f"optimizer must be SGD(...) or Adam(...); got {optimizer!r}")
    n = net.n_parameters
    return OptimizerState(0, np.zeros(n), np.zeros(n) if isinstance(optimizer, Adam) else None)


def optimizer_step(net: MLP, grads: Gradients, optimizer: SGD | Adam, state: OptimizerState) -> None:
    """One optimiser step: update ``net``'s parameters and ``state`` in place.

    Examples
    --------
    >>> net = MLP([[[1.0]]], [[0.0]], ["identity"])
    >>> g = Gradients([np.array([[2.0]])], [np.array([0.0])])
    >>> opt = SGD(lr=0.1)
    >>> optimizer_step(net, g, opt, init_optimizer(opt, net))
    >>> net.weights[0].tolist()                   # 1 - 0.1 * 2
    [[0.8]]
    """
    if not isinstance(optimizer, (SGD, Adam)):
        raise TypeError(f"optimizer must be SGD(...) or Adam(...); got {optimizer!r}")
    theta = net.flat_params()  # updating this vector updates every weight and bias
    g = grads.flat()
    if g.shape != theta.shape:
        raise ValueError(f"gradients have {g.size} entries but the network has {theta.size} parameters")
    if state.m.shape != theta.shape or (isinstance(optimizer, Adam) and state.v is None):
        raise ValueError("the optimiser state does not match the network (use init_optimizer(optimizer, net))")
    state.t += 1
    if isinstance(optimizer, SGD):
        if optimizer.momentum:
            state.m *= optimizer.momentum
            state.m += g
            g = state.m
        theta -= optimizer.lr * g
    else:
        b1, b2, t, m, v = optimizer.beta1, optimizer.beta2, state.t, state.m, state.v
        m *= b1
        m += (1 - b1) * g  # running mean of g
        v *= b2
        v += (1 - b2) * (g * g)  # running mean of g^2
        m_hat = m / (1 - b1**t)  # bias corrections: m and v start at zero
        v_hat = v / (1 - b2**t)
        theta -= optimizer.lr * m_hat / (np.sqrt(v_hat) + optimizer.eps)


# ----------------------------------------------------------------------
# Training
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FitResult:
    """Result of :func:`fit`.

    Attributes
    ----------
    net : MLP
        The trained network (a copy: the network passed in is not changed).
    losses : ndarray, shape (iterations,)
        Loss on each mini-batch, before its update.
    eval_steps, eval_losses : ndarray
        With ``eval_every = k``: the loss on the whole data set after
        ``0, k, 2k, ...`` updates (and after the last one).  Empty otherwise.
    optimizer_state : OptimizerState
        The optimiser's state at the end, to continue training with
        ``fit(result.net, ..., state=result.optimizer_state)``.
    iterations : int
        Number of updates asked for.
    diverged : bool
        True if a mini-batch loss became infinite or NaN.  Training stops
        there (a :class:`DivergenceWarning` is issued); the remaining
        ``losses`` are NaN and ``net`` holds the last, non-finite, weights.
    """

    net: MLP
    losses: np.ndarray
    eval_steps: np.ndarray
    eval_losses: np.ndarray
    optimizer_state: OptimizerState
    iterations: int
    diverged: bool = False


def fit(
    net: MLP,
    X: np.ndarray,
    y: np.ndarray,
    *,
    iterations: int | None = None,
    epochs: int | None = None,
    batch_size: int = 32,
    optimizer: SGD | Adam | None = None,
    loss: str = "mse",
    rng: np.random.Generator | int,
    state: OptimizerState | None = None,
    eval_every: int | None = None,
    progress: bool = False,
) -> FitResult:
    """Train a copy of ``net`` on ``(X, y)`` by mini-batch gradient descent.

    Give exactly one of ``iterations`` and ``epochs``:

    * ``iterations=T``: ``T`` updates, each on ``batch_size`` samples drawn
      uniformly **with replacement** (the lecture's
      ``np.random.choice(N, batch_size)``);
    * ``epochs=E``: ``E`` passes over a fresh random permutation of the
      data, in batches of ``batch_size`` (the last one may be smaller).

    Parameters
    ----------
    net : MLP
        Starting point; not modified.
    X : array_like, shape (N, n_in)
    y : array_like, shape (N, n_out), or (N,) for one output
    batch_size : int
        Samples per update; ``batch_size = N`` with ``epochs`` is full-batch
        gradient descent.
    optimizer : SGD or Adam, optional
        Default ``SGD(lr=1e-3)``, the lecture's choice.
    loss : {"mse", "huber"}
    rng : numpy.random.Generator or int
        Draws the mini-batches.
    state : OptimizerState, optional
        Continue from an earlier run's ``optimizer_state`` (a copy is used).
    eval_every : int, optional
        Also record the loss on the whole data set every this many updates.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    FitResult

    Examples
    --------
    A line through noiseless data, fitted by full-batch gradient descent:

    >>> X = np.linspace(-1, 1, 20).reshape(-1, 1)
    >>> net = MLP([[[0.0]]], [[0.0]], ["identity"])
    >>> res = fit(net, X, 3 * X - 1, epochs=300, batch_size=20, optimizer=SGD(lr=0.3),
    ...           rng=0)
    >>> round(float(res.net.weights[0][0, 0]), 6), round(float(res.net.biases[0][0]), 6)
    (3.0, -1.0)
    >>> res.iterations, res.losses.shape
    (300, (300,))
    """
    X = _check_inputs(net, X)
    _check_finite(X, "X")
    y = _check_targets(net, X, y)
    _check_finite(y, "y")
    N = X.shape[0]
    if N == 0:
        raise ValueError("X has no rows: nothing to fit")
    check_count(batch_size, "batch_size")
    if (iterations is None) == (epochs is None):
        raise ValueError("give exactly one of iterations= and epochs=")
    for name, value in (("iterations", iterations), ("epochs", epochs), ("eval_every", eval_every)):
        if value is not None:
            check_count(value, name)
    optimizer = SGD(lr=1e-3) if optimizer is None else optimizer
    loss_fn = _loss_fn(loss)
    rng = check_generator(rng)
    net = net.copy()
    state = init_optimizer(optimizer, net) if state is None else state.copy()

    if iterations is not None:
        batches = (rng.integers(0, N, size=batch_size) for _ in range(iterations))
        total = iterations
    else:
        per_epoch = -(-N // batch_size)
        total = epochs * per_epoch
        batches = (
            perm[i : i + batch_size]
            for perm in (rng.permutation(N) for _ in range(epochs))
            for i in range(0, N, batch_size)
        )

    losses = np.full(total, np.nan)
    diverged = False
    eval_steps: list[int] = []
    eval_losses: list[float] = []

    def evaluate(step: int) -> None:
        eval_steps.append(step)
        eval_losses.append(loss_fn(forward(net, X)[0], y)[0])

    batches = progress_bar(batches, progress, "fit", total=total, leave=False)
    with np.errstate(over="ignore", invalid="ignore"):  # divergence is detected and reported below
        for t, idx in enumerate(batches):
            if eval_every and t % eval_every == 0:
                evaluate(t)
            out, cache = forward(net, X[idx])
            losses[t], grad_out = loss_fn(out, y[idx])
            if not np.isfinite(losses[t]):
                diverged = True
                warnings.warn(
                    f"training diverged: the mini-batch loss is {losses[t]} at step {t} "
                    f"(try a smaller learning rate than {optimizer.lr})",
                    DivergenceWarning,
                    stacklevel=2,
                )
                break
            optimizer_step(net, backward(net, cache, grad_out), optimizer, state)
        if eval_every and not diverged:
            evaluate(total)
    steps_arr, evals_arr = np.array(eval_steps, dtype=int), np.array(eval_losses, dtype=float)
    for a in (losses, steps_arr, evals_arr):
        a.flags.writeable = False
    return FitResult(net, losses, steps_arr, evals_arr, state, total, diverged)


# ----------------------------------------------------------------------
# Save and load
# ----------------------------------------------------------------------


def save(net: MLP, path: str | PathLike) -> Path:
    """Write the weights, biases and activations to an ``.npz`` file.

    numpy appends ``.npz`` to a path without that suffix; the path actually
    written is returned.  :func:`load` restores the network exactly (float64
    is stored as is).

    Examples
    --------
    >>> import tempfile, os
    >>> net = init_mlp([2, 5, 3], hidden="sigmoid", rng=1)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     back = load(save(net, os.path.join(d, "q_net")))
    >>> back.activations, all(np.array_equal(p, q) for p, q in zip(net.params(), back.params()))
    (('sigmoid', 'identity'), True)
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    arrays = {"format": np.array(_FORMAT), "activations": np.array(net.activations)}
    for l, (W, b) in enumerate(zip(net.weights, net.biases)):
        arrays[f"W{l}"] = W
        arrays[f"b{l}"] = b
    np.savez(path, **arrays)
    return path


def load(path: str | PathLike) -> MLP:
    """Read a network written by :func:`save` (no pickles are loaded)."""
    with np.load(path, allow_pickle=False) as data:
        if "format" not in data.files or str(data["format"]) != _FORMAT:
            raise ValueError(f"{path} was not written by rlcourse.nn.save (no '{_FORMAT}' format tag)")
        acts = tuple(str(a) for a in data["activations"])
        weights = [data[f"W{l}"] for l in range(len(acts))]
        biases = [data[f"b{l}"] for l in range(len(acts))]
    return MLP(weights, biases, acts)
