"""Numba kernels for Larson's cirrus walker (SPEC "One step"), on flat float64 state vectors.

Physical state
--------------
The whole physical state of an N-cirrus walker is one contiguous float64 vector of length
``walker.layout.state_size(N) = 3 + 7 N`` (a snapshot is ``state.copy()``; a batch is a ``(B, 3 + 7 N)`` array):

=========================  =====================================================
slice                      content
=========================  =====================================================
``[0], [1]``               cell centre ``c`` (x, y)
``[2]``                    heading ``theta``
``BX + i``, ``BY + i``     base ``b_i`` of cirrus i (world frame)
``PX + i``, ``PY + i``     attachment point ``p_i`` (equals ``b_i`` while moving)
``FX + i``, ``FY + i``     force ``f_i`` left by the previous step
``MODE + i``               mode ``m_i``: 0.0 attached, 1.0 free/moving
=========================  =====================================================

with ``BX = 3, BY = 3 + N, PX = 3 + 2N, PY = 3 + 3N, FX = 3 + 4N, FY = 3 + 5N, MODE = 3 + 6N``.

One step (``step_inplace``), in SPEC's order of operations:

1. ``F = sum f_i``; ``tau = sum cross(b_i - c, f_i)`` with the forces of the previous step.
2. translate: ``d = F / eta``; ``c += d``; all bases, and the attachment points of moving cirri.
3. rotate: ``alpha = tau / eta_rot``; ``theta += alpha`` (wrapped into (-2 pi, 2 pi]); rotate the
   bases, and the attachment points of moving cirri, about the new ``c``.
4. new forces: attached ``f_i = k (p_i - b_i)``; moving ``f_i = F_c (cos theta, sin theta)``.
5. command (``leg`` >= 0, 0-based) succeeds when ``u < p_switch``: ``p_a = b_a``, ``m_a`` flips.
   Its force is *not* recomputed: a command moves the cell only two steps later.
6. stretch release: rule ``commanded`` tests cirrus ``a``, rule ``all`` every attached cirrus in
   index order; a cirrus stretched beyond ``detachment_length`` lets go (``p_i = b_i``).

The noisy walker replaces step 5 by spontaneous switching of every cirrus (P10, P01).
Random draws enter as uniforms in [0, 1) computed by the caller, so every kernel is a pure
function of its arguments and results are reproducible from a seed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from walker.params import (PRM_DETACH, PRM_ETA, PRM_ETA_ROT, PRM_FORCE, PRM_P01, PRM_P10, PRM_P_SWITCH,
                           PRM_RULE_ALL, PRM_SPRING)

TWO_PI = 2.0 * math.pi
NO_LEG = -1  # "no command" for the 0-based kernels

from walker.layout import CX, CY, HEADER, THETA, initial_state, offsets  # noqa: F401  (re-exported)


@njit(cache=True, inline="always")
def n_cirri_of(size: int) -> int:
    return (size - HEADER) // 7


@njit(cache=True, inline="always")
def _move(s, n, prm):
    """Steps 1-4: move the cell with the forces of the previous step, then set the new forces.

    Returns ``|d|``. Step 4 is fused into the rotation loop: cirrus i's new force depends only on
    its own new base and attachment point and on the new heading, so the arithmetic (and every
    bit of the result) is that of the four steps done one after the other.
    """
    bx, by, px, py, fx, fy, md = 3, 3 + n, 3 + 2 * n, 3 + 3 * n, 3 + 4 * n, 3 + 5 * n, 3 + 6 * n
    cx = s[CX]
    cy = s[CY]
    sfx = 0.0
    sfy = 0.0
    tau = 0.0
    for i in range(n):  # step 1
        fxi = s[fx + i]
        fyi = s[fy + i]
        sfx += fxi
        sfy += fyi
        tau += (s[bx + i] - cx) * fyi - (s[by + i] - cy) * fxi
    dx = sfx / prm[PRM_ETA]  # step 2
    dy = sfy / prm[PRM_ETA]
    cx += dx
    cy += dy
    s[CX] = cx
    s[CY] = cy
    alpha = tau / prm[PRM_ETA_ROT]  # step 3
    theta = s[THETA] + alpha
    if theta > TWO_PI:
        theta -= TWO_PI
    if theta < -TWO_PI:
        theta += TWO_PI
    s[THETA] = theta
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    spring = prm[PRM_SPRING]  # step 4 constants
    hx = prm[PRM_FORCE] * math.cos(theta)
    hy = prm[PRM_FORCE] * math.sin(theta)
    for i in range(n):
        ux = s[bx + i] + dx - cx
        uy = s[by + i] + dy - cy
        nbx = cx + ca * ux - sa * uy
        nby = cy + sa * ux + ca * uy
        s[bx + i] = nbx
        s[by + i] = nby
        if s[md + i] != 0.0:  # moving: the tip travels with the base, and pushes along the heading
            ux = s[px + i] + dx - cx
            uy = s[py + i] + dy - cy
            s[px + i] = cx + ca * ux - sa * uy
            s[py + i] = cy + sa * ux + ca * uy
            s[fx + i] = hx
            s[fy + i] = hy
        else:  # attached: the stretched cirrus pulls the base back towards its attachment point
            s[fx + i] = spring * (s[px + i] - nbx)
            s[fy + i] = spring * (s[py + i] - nby)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always")
def _switch(s, n, i):
    """Toggle cirrus i: the attachment point resets to the base and the mode flips."""
    s[3 + 2 * n + i] = s[3 + i]
    s[3 + 3 * n + i] = s[3 + n + i]
    s[3 + 6 * n + i] = 1.0 - s[3 + 6 * n + i]


@njit(cache=True, inline="always")
def _overstretched(s, n, i, limit):
    ex = s[3 + i] - s[3 + 2 * n + i]
    ey = s[3 + n + i] - s[3 + 3 * n + i]
    return s[3 + 6 * n + i] == 0.0 and math.sqrt(ex * ex + ey * ey) > limit


@njit(cache=True, inline="always")
def _release_all(s, n, limit):
    """Step 6, rule ``all``: every over-stretched attached cirrus lets go. Returns the count."""
    released = 0
    for i in range(n):
        if _overstretched(s, n, i, limit):
            _switch(s, n, i)
            released += 1
    return released


@njit(cache=True)
def step_inplace(s, leg, u, prm):
    """Advance state vector ``s`` by one step with 0-based ``leg`` (``-1`` = none); return the reward.

    ``u`` is a uniform draw in [0, 1): the toggle succeeds when ``u < p_switch``. The reward is the
    change of the centre's x.
    """
    n = n_cirri_of(s.shape[0])
    x0 = s[CX]
    _move(s, n, prm)
    if leg >= 0 and u < prm[PRM_P_SWITCH]:
        _switch(s, n, leg)
    if prm[PRM_RULE_ALL] != 0.0:
        _release_all(s, n, prm[PRM_DETACH])
    elif leg >= 0 and _overstretched(s, n, leg, prm[PRM_DETACH]):
        _switch(s, n, leg)
    return s[CX] - x0


@njit(cache=True)
def step_batch(states, legs, us, prm, rewards):
    """Step B states in place: ``states`` (B, S), ``legs`` (B,) int (0-based, -1 none), ``us`` (B,).

    Writes the B rewards into ``rewards`` and returns it. Row b gives exactly what
    ``step_inplace(states[b], legs[b], us[b], prm)`` gives.
    """
    for b in range(states.shape[0]):
        rewards[b] = step_inplace(states[b], legs[b], us[b], prm)
    return rewards


@njit(cache=True)
def rollout_inplace(s, legs, us, prm, out_xytheta, out_modes):
    """Run a whole command sequence from ``s`` (modified in place), recording every state.

    ``out_xytheta`` is (T+1, 3) and ``out_modes`` (T+1, N) uint8; row 0 is the start state.
    """
    n = n_cirri_of(s.shape[0])
    md = 3 + 6 * n
    T = legs.shape[0]
    for t in range(T + 1):
        if t > 0:
            step_inplace(s, legs[t - 1], us[t - 1], prm)
        out_xytheta[t, 0] = s[CX]
        out_xytheta[t, 1] = s[CY]
        out_xytheta[t, 2] = s[THETA]
        for i in range(n):
            out_modes[t, i] = np.uint8(s[md + i])


@njit(cache=True)
def committed_gain(s, prm, horizon):
    """The x-displacement of the next ``min(horizon, 2)`` steps, which no future command can change.

    A command acts on the forces only two steps later, so the next two displacements are already
    fixed by the state: this is what a depth-limited search may add at its leaves exactly.
    """
    if horizon <= 0:
        return 0.0
    t = s.copy()
    gain = step_inplace(t, NO_LEG, 0.0, prm)
    if horizon >= 2:
        gain += step_inplace(t, NO_LEG, 0.0, prm)
    return gain


@njit(cache=True)
def noisy_walk(s, uniforms, prm, out_xy):
    """Larson's noisy walker: no commands, spontaneous switching, release rule ``all``.

    ``uniforms`` is (T, N): draw ``uniforms[t, i]`` decides cirrus i's switch at step t (a moving
    cirrus attaches when it is < P10, an attached one lets go when it is < P01), cirri in index
    order. ``out_xy`` (T+1, 2) receives the centre. Returns ``(releases_spontaneous,
    releases_pulled, mean_moving, summed_displacement)``; mean_moving averages over the states
    before each step (the first included).
    """
    n = n_cirri_of(s.shape[0])
    md = 3 + 6 * n
    T = uniforms.shape[0]
    p10 = prm[PRM_P10]
    p01 = prm[PRM_P01]
    spontaneous = 0
    pulled = 0
    moving_sum = 0.0
    travelled = 0.0
    out_xy[0, 0] = s[CX]
    out_xy[0, 1] = s[CY]
    for t in range(T):
        for i in range(n):
            moving_sum += s[md + i]
        travelled += _move(s, n, prm)
        for i in range(n):
            if s[md + i] != 0.0:
                if uniforms[t, i] < p10:
                    _switch(s, n, i)
            elif uniforms[t, i] < p01:
                _switch(s, n, i)
                spontaneous += 1
        pulled += _release_all(s, n, prm[PRM_DETACH])
        out_xy[t + 1, 0] = s[CX]
        out_xy[t + 1, 1] = s[CY]
    return spontaneous, pulled, moving_sum / max(T, 1), travelled


@njit(cache=True, inline="always")
def attached_count(s, n):
    md = 3 + 6 * n
    count = 0
    for i in range(n):
        if s[md + i] == 0.0:
            count += 1
    return count


@njit(cache=True, inline="always")
def legal_into(s, n, previous_leg, min_attached, no_repeat, out):
    """Gait-rule mask for state ``s`` into ``out`` (N,) bool; returns the number of legal legs.

    ``previous_leg`` is 0-based (-1 none). Same rules as ``walker.gait.GaitRules.legal_mask``.
    """
    md = 3 + 6 * n
    attached = attached_count(s, n)
    count = 0
    for i in range(n):
        after = attached + 1 if s[md + i] != 0.0 else attached - 1
        ok = after >= min_attached and not (no_repeat and i == previous_leg)
        out[i] = ok
        if ok:
            count += 1
    return count


@njit(cache=True)
def gait_state_of(s):
    """The gait-state bitmask (leg 1 = most significant bit) of a state vector."""
    n = n_cirri_of(s.shape[0])
    md = 3 + 6 * n
    g = 0
    for i in range(n):
        g = (g << 1) | (1 if s[md + i] != 0.0 else 0)
    return g
