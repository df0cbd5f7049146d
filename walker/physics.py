"""Numba kernels for Larson's cirrus walker ([One step](../model.md#one-step) of the model), on flat
float64 state vectors.

Physical state
--------------
The whole physical state of an N-cirrus walker is one contiguous float64 vector of length
``walker.layout.state_size(N)`` (a snapshot is ``state.copy()``; a batch is a ``(B, S)`` array).
:mod:`walker.layout` names its parts: ``CX, CY`` (cell centre ``c``), ``THETA`` (heading), then
one block of N values per quantity, cirrus i at ``HEADER + block * N + i``: ``BASE_X, BASE_Y``
(base ``b_i``), ``TIP_X, TIP_Y`` (attachment point ``p_i``, equal to ``b_i`` while moving),
``FORCE_X, FORCE_Y`` (force ``f_i`` left by the previous step) and ``MODE`` (0.0 attached,
1.0 free/moving).

One step (``step_inplace``), in the model's order of operations:

1. ``F = sum f_i``; ``tau = sum cross(b_i - c, f_i)`` with the forces of the previous step.
2. translate: ``d = F / eta``; ``c += d``; all bases, and the attachment points of moving cirri.
3. rotate: ``alpha = tau / eta_rot``; ``theta += alpha`` (wrapped into (-2 pi, 2 pi]); rotate the
   bases, and the attachment points of moving cirri, about the new ``c``.
4. new forces: attached ``f_i = k (p_i - b_i)``; moving ``f_i = F_c (cos theta, sin theta)``.
5. command (``leg`` >= 0, 0-based) succeeds when ``u < p_switch``: ``p_a = b_a``, ``m_a`` flips.
   Its force is *not* recomputed: a command moves the cell only ``LAG = 2`` steps later.
6. stretch release: rule ``commanded`` tests cirrus ``a``, rule ``all`` every attached cirrus in
   index order; a cirrus stretched beyond ``detachment_length`` lets go (``p_i = b_i``).

The noisy walker replaces step 5 by spontaneous switching of every cirrus (P10, P01).
Random draws enter as uniforms in [0, 1) computed by the caller (``walker.model.toggle_draws``),
so every kernel is a pure function of its arguments and results are reproducible from a seed.

The gait rules are not here: they are :mod:`walker.rules`, the one implementation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from walker import kernel_cache, layout
from walker.layout import (BASE_X, BASE_Y, CX, CY, FORCE_X, FORCE_Y, HEADER, LAG, MODE, THETA, TIP_X, TIP_Y,
                           initial_state, offsets)
from walker.params import (PRM_DETACH, PRM_ETA, PRM_ETA_ROT, PRM_FORCE, PRM_P01, PRM_P10, PRM_P_SWITCH,
                           PRM_RULE_ALL, PRM_SPRING)

kernel_cache.watch_numba()  # this module defines kernels: numba's compiles are watched (the cache lock)

__all__ = ["CX", "CY", "THETA", "HEADER", "NO_LEG", "initial_state", "offsets", "n_cirri_of", "step_inplace",
           "step_batch", "step_command_inplace", "rollout_inplace", "committed_gain", "advance_committed", "noisy_walk", "attached_count", "gait_state_of"]

TWO_PI = 2.0 * math.pi
NO_LEG = -1  # "no command" for the 0-based kernels

# walker.layout's own function, compiled: the same arithmetic in Python and in the kernels
n_cirri_of = njit(cache=True, inline="always")(layout.n_cirri_of)


@njit(cache=True, inline="always")
def _move(s, n, prm):
    """Steps 1-4: move the cell with the forces of the previous step, then set the new forces.

    Returns ``|d|``. Step 4 is fused into the rotation loop: cirrus i's new force depends only on
    its own new base and attachment point and on the new heading, so the arithmetic (and every
    bit of the result) is that of the four steps done one after the other.
    """
    bx, by, px, py = HEADER + BASE_X * n, HEADER + BASE_Y * n, HEADER + TIP_X * n, HEADER + TIP_Y * n
    fx, fy, md = HEADER + FORCE_X * n, HEADER + FORCE_Y * n, HEADER + MODE * n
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
    s[HEADER + TIP_X * n + i] = s[HEADER + BASE_X * n + i]
    s[HEADER + TIP_Y * n + i] = s[HEADER + BASE_Y * n + i]
    s[HEADER + MODE * n + i] = 1.0 - s[HEADER + MODE * n + i]


@njit(cache=True, inline="always")
def _overstretched(s, n, i, limit):
    ex = s[HEADER + BASE_X * n + i] - s[HEADER + TIP_X * n + i]
    ey = s[HEADER + BASE_Y * n + i] - s[HEADER + TIP_Y * n + i]
    return s[HEADER + MODE * n + i] == 0.0 and math.sqrt(ex * ex + ey * ey) > limit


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
def step_command_inplace(s, command, us, prm):
    """One step with a command (``walker.commands``): ``command`` is an N-bit mask (leg 1 the most
    significant bit, 0 = none); every commanded cirrus toggles when its own uniform (``us[j]`` for
    the j-th commanded leg in leg order) is below ``p_switch``; rule ``commanded`` then tests every
    commanded cirrus. A one-leg command gives exactly :func:`step_inplace`.

    Steps 5 and 6 are fused into one walk over the commanded legs, which stops after the last one:
    a cirrus's toggle and its stretch test read and write only that cirrus (its base has already
    moved in steps 1-4), so toggling all and then testing all gives the very same bits. Rule
    ``all`` still releases in index order after every toggle.
    """
    n = n_cirri_of(s.shape[0])
    x0 = s[CX]
    _move(s, n, prm)
    rule_all = prm[PRM_RULE_ALL] != 0.0
    rest = command
    i = 0
    j = 0
    while rest != 0 and i < n:  # steps 5 and 6 (rule commanded), leg order
        bit = np.int64(1) << (n - 1 - i)
        if rest & bit:
            rest ^= bit
            if us[j] < prm[PRM_P_SWITCH]:
                _switch(s, n, i)
            j += 1
            if not rule_all and _overstretched(s, n, i, prm[PRM_DETACH]):
                _switch(s, n, i)
        i += 1
    if rule_all:
        _release_all(s, n, prm[PRM_DETACH])
    return s[CX] - x0


@njit(cache=True)
def walk_commands(s, commands, draws, draw_starts, prm, out):
    """Execute ``commands`` (T,) from ``s`` in place, step t's toggle uniforms being
    ``draws[draw_starts[t]:draw_starts[t + 1]]``; ``out`` (T+1, S) receives every state, row 0 the
    start. The simulator's loop, in one kernel call (a call per step would cost more than the step)."""
    out[0] = s
    for t in range(commands.shape[0]):
        step_command_inplace(s, commands[t], draws[draw_starts[t]:draw_starts[t + 1]], prm)
        out[t + 1] = s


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
    md = HEADER + MODE * n
    T = legs.shape[0]
    for t in range(T + 1):
        if t > 0:
            step_inplace(s, legs[t - 1], us[t - 1], prm)
        out_xytheta[t, CX] = s[CX]  # the columns are the state's header: x, y, theta
        out_xytheta[t, CY] = s[CY]
        out_xytheta[t, THETA] = s[THETA]
        for i in range(n):
            out_modes[t, i] = np.uint8(s[md + i])


@njit(cache=True)
def committed_gain(s, prm, horizon):
    """The x-displacement of the next ``min(horizon, LAG)`` steps, which no future command can change.

    A command moves the cell only ``LAG = 2`` steps later, so the next ``LAG`` displacements are
    already fixed by the state: this is what a depth-limited search may add at its leaves exactly.
    """
    if horizon <= 0:  # nothing is committed: no copy (MCTS asks at the horizon)
        return 0.0
    return advance_committed(s.copy(), prm, horizon)


@njit(cache=True)
def advance_committed(s, prm, horizon):
    """:func:`committed_gain`, advancing ``s`` itself by those command-free steps: for a scratch state
    the caller discards (scoring a child), which saves the copy."""
    if horizon <= 0:
        return 0.0
    none = np.int64(NO_LEG)  # (not the global itself: step_inplace would compile again for the literal -1)
    gain = step_inplace(s, none, 0.0, prm)
    for _ in range(1, min(horizon, LAG)):
        gain += step_inplace(s, none, 0.0, prm)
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
    md = HEADER + MODE * n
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


# -- gait states and gait rules -------------------------------------------------------------------

@njit(cache=True, inline="always")
def attached_count(s, n):
    """Number of attached cirri (mode 0) of state vector ``s``."""
    md = HEADER + MODE * n
    count = 0
    for i in range(n):
        if s[md + i] == 0.0:
            count += 1
    return count


@njit(cache=True)
def gait_state_of(s):
    """The gait-state bitmask (leg 1 = most significant bit) of a state vector."""
    n = n_cirri_of(s.shape[0])
    md = HEADER + MODE * n
    g = 0
    for i in range(n):
        g = (g << 1) | (1 if s[md + i] != 0.0 else 0)
    return g
