"""Numba kernels of the walker environments: observe, mask and step a batch of walkers in place.

One compiled call steps, observes and masks every walker of a batch; :class:`walker.env.EuplotesEnv`
is the batch of one. The observation's fields and offsets are :mod:`walker.layout`'s ``OBS_*``
(meanings in the EuplotesEnv manual); the gait rules and the penalty rule are
:mod:`walker.physics`'s ``legal_into`` and ``breaks_rules_after_step``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from walker import layout, physics
from walker.layout import (BASE_X, BASE_Y, CX, CY, FORCE_X, FORCE_Y, HEADER, MODE, OBS_ACROSS, OBS_ALONG,
                           OBS_HEADING, OBS_MODES, OBS_PENDING, OBS_PREVIOUS, OBS_ROTATION, THETA, TIP_X, TIP_Y)
from walker.params import PRM_ETA, PRM_ETA_ROT

# walker.layout's own function, compiled: the kernels and the spaces use the same offsets
obs_start = njit(cache=True, inline="always")(layout.obs_start)


@njit(cache=True)
def observe_into(s, n, prev, theta0, inv_len, rim, prm, out):
    """The observation of state ``s`` into ``out`` (float32, ``layout.observation_size(n)``).

    ``prev`` is the 0-based previous leg (-1 none), ``theta0`` the reward direction, ``inv_len``
    ``1 / detachment_length`` and ``rim`` half the layout's span.
    """
    bx, by, px, py = HEADER + BASE_X * n, HEADER + BASE_Y * n, HEADER + TIP_X * n, HEADER + TIP_Y * n
    fx, fy, md = HEADER + FORCE_X * n, HEADER + FORCE_Y * n, HEADER + MODE * n
    o_along, o_across = obs_start(OBS_ALONG, n), obs_start(OBS_ACROSS, n)
    o_modes, o_prev = obs_start(OBS_MODES, n), obs_start(OBS_PREVIOUS, n)
    o_heading, o_pending, o_rotation = obs_start(OBS_HEADING, n), obs_start(OBS_PENDING, n), obs_start(OBS_ROTATION, n)
    th = s[THETA]
    c = math.cos(th)
    sn = math.sin(th)
    cx = s[CX]
    cy = s[CY]
    sfx = 0.0
    sfy = 0.0
    tau = 0.0
    for i in range(n):
        m = s[md + i]
        out[o_modes + i] = m
        if m == 0.0:
            ex = s[px + i] - s[bx + i]
            ey = s[py + i] - s[by + i]
            out[o_along + i] = (c * ex + sn * ey) * inv_len
            out[o_across + i] = (c * ey - sn * ex) * inv_len
        else:
            out[o_along + i] = 0.0
            out[o_across + i] = 0.0
        out[o_prev + i] = 1.0 if i == prev else 0.0
        fxi = s[fx + i]
        fyi = s[fy + i]
        sfx += fxi
        sfy += fyi
        tau += (s[bx + i] - cx) * fyi - (s[by + i] - cy) * fxi
    out[o_heading] = math.cos(th - theta0)
    out[o_heading + 1] = math.sin(th - theta0)
    dx = sfx / prm[PRM_ETA]  # the next step's displacement (SPEC step 2), already fixed
    dy = sfy / prm[PRM_ETA]
    out[o_pending] = (c * dx + sn * dy) * inv_len
    out[o_pending + 1] = (c * dy - sn * dx) * inv_len
    out[o_rotation] = tau / prm[PRM_ETA_ROT] * rim * inv_len


@njit(cache=True)
def mask_into(s, n, prev, min_attached, no_repeat, noop, legal, out):
    """Action mask (int8) into ``out`` (``legal``: (N,) bool scratch); returns the number of legal
    toggles (the no-op not counted)."""
    count = physics.legal_into(s, n, prev, min_attached, no_repeat, legal)
    for i in range(n):
        out[i] = 1 if legal[i] else 0
    if noop:
        out[n] = 1  # the no-op action, always allowed
    return count


@njit(cache=True)
def step_rows(states, actions, us, prm, prev, theta0, ux, uy, min_attached, no_repeat, noop, penalty,
              refuse, refusal_penalty, inv_len, rim, obs, masks, rewards, broken, n_legal):
    """Step every row b of ``states`` with action ``actions[b]`` (``n`` = no-op) and observe it.

    Writes the observation, the mask of the next state, the reward (displacement along
    ``(ux, uy)``, minus ``penalty`` when ``physics.breaks_rules_after_step``), whether the action
    was forbidden by the mask *before* the step, and the number of legal toggles in the next
    state. With ``refuse`` a forbidden toggle is not executed: the step is command-free, costs
    ``refusal_penalty`` and leaves ``prev`` as it was. ``prev`` (the 0-based previous leg, -1
    none) is updated in place.
    """
    n = physics.n_cirri_of(states.shape[1])
    legal = np.empty(n, np.bool_)
    for b in range(states.shape[0]):
        s = states[b]
        a = actions[b]
        leg = a if a < n else physics.NO_LEG
        physics.legal_into(s, n, prev[b], min_attached, no_repeat, legal)
        forbidden = leg >= 0 and not legal[leg]
        refused = forbidden and refuse
        if refused:
            leg = physics.NO_LEG
        x0 = s[CX]
        y0 = s[CY]
        physics.step_inplace(s, leg, us[b], prm)
        r = (s[CX] - x0) * ux[b] + (s[CY] - y0) * uy[b]
        if penalty != 0.0 and physics.breaks_rules_after_step(s, n, leg, prev[b], min_attached, no_repeat):
            r -= penalty
        if refused:
            r -= refusal_penalty
        else:
            prev[b] = leg
        rewards[b] = r
        broken[b] = forbidden
        observe_into(s, n, prev[b], theta0[b], inv_len, rim, prm, obs[b])
        n_legal[b] = mask_into(s, n, prev[b], min_attached, no_repeat, noop, legal, masks[b])


@njit(cache=True)
def observe_rows(states, prev, theta0, prm, min_attached, no_repeat, noop, inv_len, rim, obs, masks, n_legal):
    """Observe and mask every row of ``states`` (after a reset)."""
    n = physics.n_cirri_of(states.shape[1])
    legal = np.empty(n, np.bool_)
    for b in range(states.shape[0]):
        observe_into(states[b], n, prev[b], theta0[b], inv_len, rim, prm, obs[b])
        n_legal[b] = mask_into(states[b], n, prev[b], min_attached, no_repeat, noop, legal, masks[b])
