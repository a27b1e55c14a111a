"""Training speed of rlcourse.nn (the lecture's MLP) and rlcourse.dqn, against baselines run here.

MLP: one training step = forward + backward + Adam on a mini-batch of 32 for
the lecture's network 1-64-64-64-1 (three hidden ReLU layers of 64).
Baselines measured in the same run:

* the same step with the batch processed one sample at a time (a naive
  per-sample loop, accumulating gradients): what vectorising over the
  batch buys;
* a bare-numpy step with no input checks, in float64 and in float32: what
  the package's checks cost, and whether float32 would help at this size;
* numpy's matmul rate on the step's matrix shapes and on 512 x 512
  matrices, to show how far from arithmetic-bound such a small network is;
* the same step on batches of 32 and 1000 in child processes with
  OpenBLAS limited to one thread and with its default: on a 2-core machine
  whose cores are busy, two BLAS threads can make mid-sized products many
  times slower (the chapters set ``OPENBLAS_NUM_THREADS=1``).

DQN: environment steps per second on CartPole-v1 and the course pendulum,
with one gradient step per environment step (DQN and the naive version)
and with one every 4 (Mnih et al.), against the environment alone under a
random policy.

Run with ``python -m benchmarks.nn_dqn`` (about a minute).  Do not run other
CPU-heavy jobs at the same time: the numbers are wall-clock rates.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import rlcourse.envs  # noqa: F401  (registers rlcourse/Pendulum-v0)
from rlcourse import nn
from rlcourse.dqn import DQNConfig, dqn

SIZES = [1, 64, 64, 64, 1]
BATCH = 32


def best_rate(fn, n: int, repeats: int = 3) -> float:
    """Calls per second of ``fn`` (best of ``repeats`` timings of ``n`` calls)."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, time.perf_counter() - start)
    return n / best


def lecture_data() -> tuple[np.ndarray, np.ndarray]:
    x = np.linspace(-1.5, 1.5, 1000).reshape(-1, 1)
    return x, x**3 + 0.5 * np.sin(10 * x)


def _training_setup():
    """The lecture's data, a fresh MLP, Adam and its state, and the batch generator, all seeded."""
    x, y = lecture_data()
    net = nn.init_mlp(SIZES, rng=0)
    opt = nn.Adam(1e-3)
    return x, y, net, opt, nn.init_optimizer(opt, net), np.random.default_rng(0)


def package_step(batch: int = BATCH):
    """rlcourse.nn: forward, loss, backward and Adam on a mini-batch (32: the lecture's)."""
    x, y, net, opt, state, rng = _training_setup()

    def step():
        idx = rng.integers(0, len(x), batch)
        out, cache = nn.forward(net, x[idx])
        _, g = nn.mse_loss(out, y[idx])
        nn.optimizer_step(net, nn.backward(net, cache, g), opt, state)

    return step


def per_sample_step():
    """The same step, but forward and backward one sample at a time."""
    x, y, net, opt, state, rng = _training_setup()

    def step():
        idx = rng.integers(0, len(x), BATCH)
        total = None
        for i in idx:
            out, cache = nn.forward(net, x[i : i + 1])
            _, g = nn.mse_loss(out, y[i : i + 1])
            grads = nn.backward(net, cache, g / BATCH)  # mean over the batch
            flat = grads.flat()
            total = flat if total is None else total + flat
        n_w = [W.size for W in net.weights]
        n_b = [b.size for b in net.biases]
        parts, offset = [], 0
        for nw, nb, W in zip(n_w, n_b, net.weights):
            parts.append(total[offset : offset + nw].reshape(W.shape))
            parts.append(total[offset + nw : offset + nw + nb])
            offset += nw + nb
        nn.optimizer_step(net, nn.Gradients(parts[0::2], parts[1::2]), opt, state)

    return step


def bare_step(dtype):
    """Forward + backward + Adam written directly in numpy, no checks, in ``dtype``."""
    x, y = (a.astype(dtype) for a in lecture_data())
    net = nn.init_mlp(SIZES, rng=0)
    Ws = [W.astype(dtype) for W in net.weights]
    bs = [b.astype(dtype) for b in net.biases]
    params = [p for pair in zip(Ws, bs) for p in pair]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    rng = np.random.default_rng(0)
    t = [0]

    def step():
        idx = rng.integers(0, len(x), BATCH)
        a = [x[idx]]
        for l, (W, b) in enumerate(zip(Ws, bs)):
            z = a[-1] @ W + b
            a.append(np.maximum(z, 0) if l < len(Ws) - 1 else z)
        delta = (2 / BATCH) * (a[-1] - y[idx])
        grads = []
        for l in reversed(range(len(Ws))):
            if l < len(Ws) - 1:
                delta = delta * (a[l + 1] > 0)
            grads = [a[l].T @ delta, delta.sum(0)] + grads
            if l:
                delta = delta @ Ws[l].T
        t[0] += 1
        c1, c2 = 1 - 0.9 ** t[0], 1 - 0.999 ** t[0]
        for p, g, mm, vv in zip(params, grads, m, v):
            mm *= 0.9
            mm += 0.1 * g
            vv *= 0.999
            vv += 0.001 * g * g
            p -= 1e-3 * (mm / c1) / (np.sqrt(vv / c2) + 1e-8)

    return step


def matmul_gflops(shapes: list[tuple[int, int, int]], n: int) -> float:
    mats = [(np.ones((a, b)), np.ones((b, c))) for a, b, c in shapes]
    flops = sum(2 * a * b * c for a, b, c in shapes)

    def run():
        for A, B in mats:
            A @ B

    return best_rate(run, n) * flops / 1e9


def step_flops() -> int:
    """Multiply-adds x 2 of the matmuls in one training step (forward 1x, backward 2x)."""
    layers = list(zip(SIZES[:-1], SIZES[1:]))
    forward = sum(2 * BATCH * i * o for i, o in layers)
    return 3 * forward


def step_rate(batch: int) -> float:
    """Training steps per second of :func:`package_step` (used by the child processes)."""
    return best_rate(package_step(batch), 2000 if batch <= 32 else 200)


def child_step_rate(batch: int, threads: str | None) -> float:
    """:func:`step_rate` in a fresh process with ``OPENBLAS_NUM_THREADS=threads`` (None: the default)."""
    env = dict(os.environ)
    env.pop("OPENBLAS_NUM_THREADS", None)
    if threads is not None:
        env["OPENBLAS_NUM_THREADS"] = threads
    out = subprocess.run(
        [sys.executable, "-c", f"from benchmarks.nn_dqn import step_rate; print(step_rate({batch}))"],
        env=env,
        cwd=Path(__file__).resolve().parents[1],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(out.stdout.strip().splitlines()[-1])


def dqn_rate(env_id: str, steps: int, repeats: int = 2, **config) -> float:
    """Environment steps per second of a DQN run (best of ``repeats`` runs)."""
    cfg = DQNConfig(total_steps=steps, learning_starts=500, **config)
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        dqn(gym.make(env_id), cfg, seed=0, progress=False)
        best = min(best, time.perf_counter() - start)
    return steps / best


def random_policy_rate(env_id: str, steps: int) -> float:
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    n = env.action_space.n
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(n)))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def table(title: str, rows: list[tuple[str, float, str]], baseline: float) -> None:
    print(f"\n{title}")
    width = max(len(r[0]) for r in rows)
    print(f"  {'':{width}}  {'rate':>12}  {'vs baseline':>11}")
    for name, rate, unit in rows:
        print(f"  {name:{width}}  {rate:9.0f} {unit:<3}  {rate / baseline:10.2f}x")


def main() -> None:
    print(f"numpy {np.__version__}; MLP {SIZES}, batch {BATCH}, {nn.init_mlp(SIZES, rng=0).n_parameters} parameters")

    package = best_rate(package_step(), 2000)
    per_sample = best_rate(per_sample_step(), 100)
    bare64 = best_rate(bare_step(np.float64), 2000)
    bare32 = best_rate(bare_step(np.float32), 2000)
    table(
        "MLP training steps per second (forward + backward + Adam); baseline: per-sample loop",
        [
            ("per-sample loop (baseline)", per_sample, "/s"),
            ("rlcourse.nn, float64", package, "/s"),
            ("bare numpy, float64, no checks", bare64, "/s"),
            ("bare numpy, float32, no checks", bare32, "/s"),
        ],
        per_sample,
    )
    small = matmul_gflops([(BATCH, 64, 64)], 20000)
    big = matmul_gflops([(512, 512, 512)], 20)
    used = package * step_flops() / 1e9
    print(
        f"\n  arithmetic: {step_flops() / 1e6:.2f} MFLOP per step -> {used:.2f} GFLOP/s achieved;"
        f" numpy matmul reaches {small:.2f} GFLOP/s on (32x64)@(64x64) and {big:.1f} GFLOP/s on 512^3:"
        f" the step is bound by per-call overhead, not arithmetic."
    )

    rows = []
    for batch in (BATCH, 1000):
        one = child_step_rate(batch, "1")
        default = child_step_rate(batch, None)
        rows += [
            (f"batch {batch}, 1 BLAS thread (baseline)", one, "/s"),
            (f"batch {batch}, default BLAS threads", default, "/s"),
        ]
    print(f"\nMLP steps per second by OpenBLAS threads (default here: {os.cpu_count()} cores); ratios vs 1 thread")
    width = max(len(r[0]) for r in rows)
    for i, (name, rate, unit) in enumerate(rows):
        print(f"  {name:{width}}  {rate:9.0f} {unit:<3}  {rate / rows[i - i % 2][1]:10.2f}x")

    for env_id, steps in (("CartPole-v1", 6000), ("rlcourse/Pendulum-v0", 4000)):
        alone = random_policy_rate(env_id, steps)
        rows = [
            ("env alone, random policy (baseline)", alone, "/s"),
            ("DQN, 1 update per step", dqn_rate(env_id, steps), "/s"),
            ("DQN, 1 update per 4 steps", dqn_rate(env_id, steps, train_every=4), "/s"),
            (
                "naive (no replay, no target), 1 update/step",
                dqn_rate(env_id, steps, replay=False, target_update=None),
                "/s",
            ),
        ]
        table(f"DQN environment steps per second on {env_id} (network 64-64, batch 32)", rows, alone)


if __name__ == "__main__":
    main()
