"""The compiled episode of :func:`rlcourse.walker_study.learn_walker_lanes` (numba, the ``fast`` extra).

:func:`episode` has the signature of ``walker_study._lanes_episode``, the
numpy lockstep it replaces, and computes the same floats: each lane is
played on its own, step after step, with the operations of
:func:`rlcourse.walker_study.learn_walker` in their order (the learning
target ``r + gamma * target``, then ``- Q``, times ``alpha``, added to
``Q``; ties of ``argmax`` to the first action).  No ``fastmath``, so no
reassociation and no fused multiply-add.  Imported on first use only.
"""

from __future__ import annotations

import numba


@numba.njit(cache=True, nogil=True)
def _first_max(q2, row):  # pragma: no cover - compiled
    best, a = q2[row, 0], 0
    for j in range(1, q2.shape[1]):
        if q2[row, j] > best:
            best, a = q2[row, j], j
    return a


@numba.njit(cache=True, nogil=True)
def episode(  # pragma: no cover - compiled; tested against learn_walker through learn_walker_lanes
    q2, explore, random_choice, tables, offsets, sarsa, alpha, gamma, start, start_base, newbase, out
):
    attempt, step_reward, first_time, advance, next_pose, next_state, foot_x = tables
    pose_off, move_off, row0 = offsets
    total, base_out, pose_out, changes = out
    n_lanes, steps = row0.size, explore.shape[0] - 1
    any_first = first_time.any()
    for i in range(n_lanes):
        pose, base = start, start_base
        max_foot = base + foot_x[start]
        n_changes, score = 0, 0.0
        row = row0[i]  # state 0, standing
        a = random_choice[0, i] if explore[0, i] else _first_max(q2, row)
        for k in range(steps):
            move = 9 * pose + a
            tried = attempt[move]
            at = pose_off[i] + tried
            r = step_reward[at]
            if any_first:
                foot_world = base + foot_x[tried]
                counted = first_time[at]
                new_ground = foot_world > max_foot
                if counted and not new_ground:
                    r = 0.0
                if counted and new_ground:
                    max_foot = foot_world
            move += move_off[i]
            s_next = next_state[move]
            pose = next_pose[move]
            base = base + advance[at]
            if s_next == newbase:
                n_changes += 1
            score += r
            row_next = row0[i] + s_next
            if sarsa[i]:
                a_next = random_choice[k + 1, i] if explore[k + 1, i] else _first_max(q2, row_next)
                target = q2[row_next, a_next]
            else:
                target = q2[row_next, _first_max(q2, row_next)]
            q2[row, a] += alpha[i] * (r + gamma[i] * target - q2[row, a])
            if not sarsa[i]:
                a_next = random_choice[k + 1, i] if explore[k + 1, i] else _first_max(q2, row_next)
            a, row = a_next, row_next
        total[i], base_out[i], pose_out[i], changes[i] = score, base, pose, n_changes
