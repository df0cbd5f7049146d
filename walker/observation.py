"""The observation of a walker state: what the Gymnasium env shows and the learned value reads.

One kernel, :func:`observe_into`, so the env (:mod:`walker.env.kernels`) and the MCTS's learned leaf
(:mod:`gait_search.value`) see the same numbers; it lives outside ``walker.env`` so that a planner
reading it does not import the env package (and Gymnasium with it). The fields and their offsets are
:mod:`walker.layout`'s ``OBS_*`` (meanings in the :class:`walker.env.EuplotesEnv` manual).
"""

from __future__ import annotations

import math

from numba import njit

from walker import layout, rules
from walker.layout import (BASE_X, BASE_Y, CX, CY, FORCE_X, FORCE_Y, HEADER, MODE, OBS_ACROSS, OBS_ALONG,
                           OBS_HEADING, OBS_MODES, OBS_PENDING, OBS_PREVIOUS, OBS_ROTATION, THETA, TIP_X, TIP_Y)
from walker.params import PRM_ETA, PRM_ETA_ROT

# walker.layout's own function, compiled: the kernels and the spaces use the same offsets
obs_start = njit(cache=True, inline="always")(layout.obs_start)


@njit(cache=True)
def observe_into(s, n, previous_command, theta0, inv_len, rim, prm, out):
    """The observation of state ``s`` into ``out`` (float32, ``layout.observation_size(n)``).

    ``previous_command`` is the bitmask commanded last (0: none), ``theta0`` the reward direction,
    ``inv_len`` ``1 / detachment_length`` and ``rim`` half the layout's span.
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
        out[o_prev + i] = 1.0 if previous_command & rules.leg_bit(n, i) else 0.0
        fxi = s[fx + i]
        fyi = s[fy + i]
        sfx += fxi
        sfy += fyi
        tau += (s[bx + i] - cx) * fyi - (s[by + i] - cy) * fxi
    out[o_heading] = math.cos(th - theta0)
    out[o_heading + 1] = math.sin(th - theta0)
    dx = sfx / prm[PRM_ETA]  # the next step's displacement (the model's step, part 2), already fixed
    dy = sfy / prm[PRM_ETA]
    out[o_pending] = (c * dx + sn * dy) * inv_len
    out[o_pending + 1] = (c * dy - sn * dx) * inv_len
    out[o_rotation] = tau / prm[PRM_ETA_ROT] * rim * inv_len
