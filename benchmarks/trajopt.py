"""MPPI's planning speed on the pendulums: the batch rollout against a Python loop over the samples.

One MPPI step evaluates ``K`` sampled control sequences of ``H`` steps
(:func:`rlcourse.trajopt.rollout_costs`), so its work is ``K x H``
*sample-steps* (one call of the model ``f`` and of the stage cost per
sample and step).  Rows, for the package's pendulum
(:func:`rlcourse.trajopt.pendulum_model`: 10 semi-implicit Euler sub-steps
per step) and Gymnasium's ``Pendulum-v1`` equations
(:func:`rlcourse.trajopt.gym_pendulum_model`), at ``H = 20`` and several ``K``:

* **loop** (the baseline): ``rollout_costs(..., vectorised=False)``, one
  :func:`rlcourse.trajopt.shooting_cost` per sample, the teaching code;
* **batch**: ``rollout_costs(..., vectorised=True)``, one call of ``f`` and
  ``cost`` per time step on all ``K`` samples (the private twin
  ``_rollout_batch``); the test suite checks that it gives the same bits;
* **MPPI step**: one whole step of :func:`rlcourse.trajopt.mppi` with the
  batch rollout (sampling, weights, average, shift), as planning steps per
  second, i.e. the control rate MPPI could sustain.

Rates are sample-steps per second, best of three repeats; the ratio column
is batch over loop (target: at least 20x).  Run with
``python -m benchmarks.trajopt`` (about half a minute) on a quiet machine:
the numbers are wall-clock rates.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from rlcourse.trajopt import gym_pendulum_model, mppi, pendulum_model, rollout_costs

HORIZON = 20
SAMPLES = (100, 1000)
LOOP_LIMIT = 1000  # the loop row is timed for K up to this (it takes about a second there)


def best_of(run: Callable[[], object], repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    models = {
        "rlcourse pendulum": (pendulum_model(), np.array([0.0, 0.0]), 5.0),
        "Pendulum-v1": (gym_pendulum_model(), np.array([np.pi, 0.0]), 2.0),
    }
    print(f"MPPI rollouts, horizon H = {HORIZON}; rates in sample-steps per second (K x H per rollout batch)")
    print(
        f"  {'model':<18}  {'K':>5}  {'loop [1/s]':>11}  {'batch [1/s]':>12}  {'batch/loop':>10}  "
        f"{'MPPI steps/s':>12}  {'MPPI sample-steps/s':>19}"
    )
    for name, ((f, cost), x0, u_max) in models.items():
        for K in SAMPLES:
            samples = np.random.default_rng(0).uniform(-u_max, u_max, size=(K, HORIZON))
            work = K * HORIZON
            batch = best_of(lambda: rollout_costs(f, cost, None, x0, samples, vectorised=True))
            if K <= LOOP_LIMIT:
                loop = best_of(lambda: rollout_costs(f, cost, None, x0, samples), repeats=1 if K >= 1000 else 3)
                loop_rate, ratio = f"{work / loop:>11.3g}", f"{loop / batch:>9.0f}x"
            else:
                loop_rate, ratio = f"{'-':>11}", f"{'-':>10}"
            n_steps = 10
            step = best_of(
                lambda: mppi(
                    f,
                    cost,
                    x0,
                    horizon=HORIZON,
                    n_samples=K,
                    sigma=1.0,
                    temperature=1.0,
                    n_steps=n_steps,
                    rng=0,
                    u_min=-u_max,
                    u_max=u_max,
                    vectorised=True,
                )
            )
            print(
                f"  {name:<18}  {K:>5}  {loop_rate}  {work / batch:>12.3g}  {ratio:>10}  "
                f"{n_steps / step:>12.0f}  {n_steps * work / step:>19.3g}",
                flush=True,
            )


if __name__ == "__main__":
    main()
