"""The simple walker's convergence study: vectorised lanes against the single-env loop.

The target of issue 5: the paper's whole study (two sweeps of four settings,
20 trials each, 600 episodes of 500 steps), for both the paper's code and its
text, in at most 60 s on the course's 2-core machine.  The baseline is the
plain learner :func:`rlcourse.walker_study.learn_walker` stepping the
Gymnasium environment, measured in the same run on a few episodes and
extrapolated to the study's number of steps.

Run with ``python -m benchmarks.walker`` (or ``make bench BENCH=walker``).
"""

from __future__ import annotations

import dataclasses
import os
import time

from rlcourse.walker_study import CODE, TEXT, convergence_studies, learn_walker, walker_tables

TARGET_SECONDS = 60.0


def _load() -> str:
    try:
        return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "load average unknown"


def main() -> None:
    print(f"before: {_load()}", flush=True)
    # the tables are built once per variant and cached; time them apart
    start = time.perf_counter()
    walker_tables(CODE.rules, CODE.reward)
    walker_tables(TEXT.rules, TEXT.reward)
    t_tables = time.perf_counter() - start

    # baseline: the single-env learner, a few episodes of each variant
    base_episodes = 4
    start = time.perf_counter()
    for config in (CODE, TEXT):
        learn_walker(dataclasses.replace(config, episodes=base_episodes), seed=0, progress=False)
    t_single = time.perf_counter() - start
    single_steps = 2 * base_episodes * CODE.steps
    single_rate = single_steps / t_single

    # the whole study: both variants, both sweeps, 20 trials, 600 episodes, in one batch of lanes
    start = time.perf_counter()
    code, text = convergence_studies([CODE, TEXT], progress=False)
    t_study = time.perf_counter() - start
    lanes = len(code.lanes.configs) + len(text.lanes.configs)
    study_steps = lanes * CODE.episodes * CODE.steps
    study_rate = study_steps / t_study

    rows = [
        ("tables (2 variants, once)", f"{t_tables:.2f} s", "", ""),
        (f"single env, {2 * base_episodes} episodes", f"{t_single:.2f} s", f"{single_rate:,.0f}", "1.0x"),
        (
            f"study, {lanes} lanes x 600 x 500",
            f"{t_study:.1f} s",
            f"{study_rate:,.0f}",
            f"{study_rate / single_rate:,.0f}x",
        ),
        ("study by the single-env loop (est.)", f"{study_steps / single_rate / 3600:.1f} h", "", ""),
    ]
    print(f"{'what':38s} {'time':>9s} {'steps/s':>12s} {'speed-up':>9s}")
    for row in rows:
        print(f"{row[0]:38s} {row[1]:>9s} {row[2]:>12s} {row[3]:>9s}")
    verdict = "OK" if t_study <= TARGET_SECONDS else "TOO SLOW"
    print(f"study: {t_study:.1f} s for {study_steps:,} walker steps; target <= {TARGET_SECONDS:.0f} s: {verdict}")
    print(f"after: {_load()}")


if __name__ == "__main__":
    main()
