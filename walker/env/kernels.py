"""Numba kernels of the walker environment: choose, step, observe and mask a batch of walkers in place.

Every walker of a batch commands a set of legs per step (a bitmask, :mod:`walker.commands`), so
one set of kernels serves every cap on legs per command; :class:`walker.env.EuplotesEnv` is the
batch of one. A step is two calls, because the draws depend on the command executed: 
:func:`choose_rows` settles what each walker executes (the request, its refusal or its
projection) and how many uniforms that takes (:func:`walker.rules.toggle_draw_count`, the one
draw rule), then the caller draws them and :func:`step_rows` steps, rewards, observes and masks.

The observation is :func:`walker.observation.observe_into` (fields and offsets: :mod:`walker.layout`'s
``OBS_*``, meanings in the EuplotesEnv manual); the gait rules are :mod:`walker.rules`; the study's penalty rule
(:func:`breaks_rules_after_step`) is the env's own.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from walker import physics, rules
from walker.layout import CX, CY
from walker.observation import observe_into

# what a command the gait rules forbid does (the manual's "illegal" argument)
REFUSE, EXECUTE, PROJECT = 0, 1, 2


@njit(cache=True, inline="always")
def breaks_rules_after_step(s, n, command, previous_command, min_attached, no_repeat, max_legs):
    """The environment's penalty rule (``penalty > 0``), judged on ``s`` *after* the step.

    True when fewer than ``min_attached`` cirri are attached now, when ``command`` shares a leg
    with ``previous_command`` while ``no_repeat`` holds, or when it names more than ``max_legs``
    legs. It differs from the gait rules of :mod:`walker.rules` on purpose (it is the study's DQN
    reward): it charges the state the step ended in, so a failed toggle (``p_switch < 1``) or a
    stretch release counts as it happened, and it keeps charging every step while too few cirri
    stay attached, whatever was commanded.
    """
    if physics.attached_count(s, n) < min_attached:
        return True
    if no_repeat and command & previous_command != 0:
        return True
    return rules.popcount(command) > max_legs


@njit(cache=True)
def mask_into(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, out):
    """The action mask (int8) into ``out``; returns whether any command is legal (False: a dead end).

    ``out[i]`` (i < N) is 1 when some legal command commands leg ``i + 1``: with one leg per
    command, exactly when toggling that leg alone is legal. An ``out`` of N + 1 entries also gets
    the empty command's legality in ``out[N]`` (the empty action of the one-leg action space).
    The rules depend only on how many legs a command releases and attaches
    (:func:`walker.rules.sizes_legal`), so whether *some* legal command releases (attaches) one
    allowed leg is the same for every such leg: two questions, asked once each.
    """
    allowed = rules.allowed_legs(n, previous_command, no_repeat)
    n_release = rules.popcount(allowed & ~gait_state)
    n_attach = rules.popcount(allowed & gait_state)
    attached = n - rules.popcount(gait_state)
    can_release, can_attach = False, False
    for r in range(min(n_release, max_legs) + 1):
        for a in range(min(n_attach, max_legs - r) + 1):
            if rules.sizes_legal(r, a, attached, min_attached, max_legs, allow_empty):
                can_release |= r > 0
                can_attach |= a > 0
    for i in range(n):
        b = rules.leg_bit(n, i)
        ok = (allowed & b) != 0 and (can_attach if gait_state & b else can_release)
        out[i] = 1 if ok else 0
    empty = rules.sizes_legal(0, 0, attached, min_attached, max_legs, allow_empty)  # the empty command's legality
    if out.shape[0] > n:
        out[n] = 1 if empty else 0
    return empty or can_release or can_attach


@njit(cache=True)
def choose_rows(states, requested, previous, min_attached, no_repeat, max_legs, allow_empty, illegal, executed,
                forbidden):
    """What each walker executes for its ``requested`` command; returns the uniforms the step needs.

    A legal request is executed as it is. A forbidden one (``forbidden[b]`` set) is, by
    ``illegal``: ``REFUSE``, not executed (the empty command); ``EXECUTE``, executed anyway;
    ``PROJECT``, replaced by its largest legal subset (:func:`walker.rules.best_subset` with unit
    keys on the requested legs: ties go to fewer released cirri, then lower legs), or the empty
    command when no subset is legal. The count returned is the sum of
    :func:`walker.rules.toggle_draw_count` over the executed commands, in row order.
    """
    n = physics.n_cirri_of(states.shape[1])
    keys = np.empty(n)
    draws = 0
    for b in range(states.shape[0]):
        gait = physics.gait_state_of(states[b])
        c = requested[b]
        bad = not rules.command_legal(gait, n, c, previous[b], min_attached, no_repeat, max_legs, allow_empty)
        if bad and illegal == REFUSE:
            c = np.int64(0)
        elif bad and illegal == PROJECT:
            for i in range(n):
                keys[i] = 1.0 if requested[b] & rules.leg_bit(n, i) else -np.inf
            c = rules.best_subset(gait, keys, previous[b], min_attached, no_repeat, max_legs, allow_empty)
            if c == rules.NO_LEGAL_COMMAND:
                c = np.int64(0)
        executed[b] = c
        forbidden[b] = bad
        draws += rules.toggle_draw_count(c)
    return draws


@njit(cache=True)
def step_rows(states, executed, refused, us, prm, previous, theta0, ux, uy, min_attached, no_repeat, max_legs,
              allow_empty, penalty, refusal_penalty, inv_len, rim, obs, masks, rewards, any_legal):
    """Step every row b of ``states`` with ``executed[b]`` (from :func:`choose_rows`) and observe it.

    ``us`` holds the rows' uniforms one after the other (``toggle_draw_count`` of each executed
    command). Writes the reward (displacement along ``(ux, uy)``, minus ``penalty`` when
    :func:`breaks_rules_after_step`, minus ``refusal_penalty`` where ``refused[b]``), the
    observation, the mask of the next state and whether any command is legal there. ``previous``
    (the bitmask commanded last) becomes the executed command, except after a refusal, which
    leaves it as it was (a refused step commanded nothing).
    """
    n = physics.n_cirri_of(states.shape[1])
    j = 0
    for b in range(states.shape[0]):
        s = states[b]
        c = executed[b]
        k = rules.toggle_draw_count(c)
        x0 = s[CX]
        y0 = s[CY]
        physics.step_command_inplace(s, c, us[j:j + k], prm)
        j += k
        r = (s[CX] - x0) * ux[b] + (s[CY] - y0) * uy[b]
        if penalty != 0.0 and breaks_rules_after_step(s, n, c, previous[b], min_attached, no_repeat, max_legs):
            r -= penalty
        if refused[b]:
            r -= refusal_penalty
        else:
            previous[b] = c
        rewards[b] = r
        observe_into(s, n, previous[b], theta0[b], inv_len, rim, prm, obs[b])
        any_legal[b] = mask_into(physics.gait_state_of(s), n, previous[b], min_attached, no_repeat, max_legs,
                                 allow_empty, masks[b])


@njit(cache=True)
def observe_rows(states, previous, theta0, prm, min_attached, no_repeat, max_legs, allow_empty, inv_len, rim, obs,
                 masks, any_legal):
    """Observe and mask every row of ``states`` (after a reset)."""
    n = physics.n_cirri_of(states.shape[1])
    for b in range(states.shape[0]):
        observe_into(states[b], n, previous[b], theta0[b], inv_len, rim, prm, obs[b])
        any_legal[b] = mask_into(physics.gait_state_of(states[b]), n, previous[b], min_attached, no_repeat,
                                 max_legs, allow_empty, masks[b])


@njit(cache=True)
def best_commands_rows(gait_states, previous, keys, min_attached, no_repeat, max_legs, allow_empty, out):
    """Per row, the legal command of highest summed per-leg ``keys[b]`` (:func:`walker.rules.best_subset`),
    ``NO_LEGAL_COMMAND`` where none is legal: how an agent with one score per leg decodes a command."""
    for b in range(gait_states.shape[0]):
        out[b] = rules.best_subset(gait_states[b], keys[b], previous[b], min_attached, no_repeat, max_legs,
                                   allow_empty)
    return out
