"""Environment steps per second of tabular Q-learning, single runs and many seeds at once.

Environments: the 4x3 grid world (``rlcourse/GridWorld-v0``) and
FrozenLake 8x8 (``FrozenLake-v1``, ``map_name="8x8"``, slippery).  The
same hyperparameters everywhere: ``alpha = 0.1``, ``gamma = 0.99``,
``epsilon = 0.1``, ``Q = 0`` at the start.  Rows:

* **plain-Python loop** (the baseline): the straightforward Q-learning
  loop written below with a list of lists for ``Q`` and Python's
  ``random`` for the agent, stepping the same Gymnasium environment;
* **rlcourse q_learning**: one run of :func:`rlcourse.control.q_learning`;
* **run_seeds, loop**: :func:`rlcourse.control.run_seeds` with
  ``vectorised=False``, i.e. the plain learner once per seed;
* **run_seeds, vectorised**: the same 100 seeds simulated at once from the
  environment's transition table (``Q`` of shape ``(100, S, A)``).

A step is one environment step of one run; rates are total steps divided
by wall time, best of three repeats.  Run with
``python -m benchmarks.learners`` (about half a minute) on a quiet machine:
the numbers are wall-clock rates.
"""

from __future__ import annotations

import os
import random
import time
from collections.abc import Callable

import gymnasium as gym

import rlcourse.envs  # noqa: F401  (registers rlcourse/GridWorld-v0)
from rlcourse.control import q_learning, run_seeds

ALPHA, GAMMA, EPSILON = 0.1, 0.99, 0.1
ENVS = {
    "4x3 grid world": (("rlcourse/GridWorld-v0",), {}, 1500),
    "FrozenLake 8x8": (("FrozenLake-v1",), {"map_name": "8x8"}, 1000),
}
N_SEEDS = 100
N_LOOPED = 10  # seeds for the looped run_seeds row (its rate does not depend on the count)


def plain_python_q_learning(env: gym.Env, n_episodes: int, seed: int) -> int:
    """The baseline: Q-learning as one would first write it, lists and ``random``. Returns the step count."""
    n_states, n_actions = env.observation_space.n, env.action_space.n
    rng = random.Random(seed)
    Q = [[0.0] * n_actions for _ in range(n_states)]
    steps = 0
    for episode in range(n_episodes):
        s, _ = env.reset(seed=seed if episode == 0 else None)
        done = False
        while not done:
            if rng.random() < EPSILON:
                a = rng.randrange(n_actions)
            else:
                best = max(Q[s])
                a = rng.choice([b for b in range(n_actions) if Q[s][b] == best])
            s_next, r, terminated, truncated, _ = env.step(a)
            target = r if terminated else r + GAMMA * max(Q[s_next])
            Q[s][a] += ALPHA * (target - Q[s][a])
            s = s_next
            steps += 1
            done = terminated or truncated
    return steps


def best_of(run: Callable[[], int], repeats: int = 3) -> tuple[int, float]:
    """(steps, best wall time) of ``repeats`` calls of ``run``, which returns its step count."""
    best, steps = float("inf"), 0
    for _ in range(repeats):
        start = time.perf_counter()
        steps = run()
        best = min(best, time.perf_counter() - start)
    return steps, best


def measure(name: str, args: tuple, kwargs: dict, n_episodes: int) -> list[tuple[str, str, int, int, float]]:
    env = gym.make(*args, **kwargs)
    common = dict(alpha=ALPHA, gamma=GAMMA, epsilon=EPSILON, progress=False)
    cases = [
        ("plain-Python loop", 1, lambda: plain_python_q_learning(env, n_episodes, seed=0)),
        ("rlcourse q_learning", 1, lambda: q_learning(env, n_episodes, seed=0, **common).n_steps),
        (
            "run_seeds, loop",
            N_LOOPED,
            lambda: int(run_seeds(q_learning, env, N_LOOPED, n_episodes, vectorised=False, **common).n_steps.sum()),
        ),
        (
            "run_seeds, vectorised",
            N_SEEDS,
            lambda: int(run_seeds(q_learning, env, N_SEEDS, n_episodes, vectorised=True, **common).n_steps.sum()),
        ),
    ]
    rows = []
    for method, runs, run in cases:
        steps, seconds = best_of(run)
        rows.append((name, method, runs, steps, seconds))
    return rows


def main() -> None:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"Q-learning, alpha={ALPHA}, gamma={GAMMA}, epsilon={EPSILON}; best of 3; load average {load:.2f}")
    header = (
        f"{'environment':<16} {'method':<22} {'runs':>5} {'episodes':>9} {'steps':>10} {'time (s)':>9} "
        f"{'steps/s':>12} {'vs baseline':>12}"
    )
    print(header)
    print("-" * len(header))
    for name, (args, kwargs, n_episodes) in ENVS.items():
        rows = measure(name, args, kwargs, n_episodes)
        baseline = rows[0][3] / rows[0][4]
        for env_name, method, runs, steps, seconds in rows:
            rate = steps / seconds
            print(
                f"{env_name:<16} {method:<22} {runs:>5} {runs * n_episodes:>9} {steps:>10,} {seconds:>9.3f} "
                f"{rate:>12,.0f} {rate / baseline:>11.1f}x"
            )


if __name__ == "__main__":
    main()
