"""The one place where planners meet the walker: stepping a command, the legal commands, the committed gain.

Every numba planner (beam, greedy, MCTS and its rollouts, the random gait, CMA-ES's decoder)
touches the walker only through the ``domain_*`` functions and ``LAG`` below, in the manner of
mctx's ``recurrent_fn``; their own randomness (random legal picks, tie-breaking) comes from
:mod:`gait_search.rng`. A command is an N-bit mask of legs (:mod:`walker.commands`; 0 is the empty
command), and one leg per step is the case ``max_legs = 1`` of the gait rules, which the kernels
take as the four values of :attr:`walker.gait.GaitRules.kernel_args` (``min_attached, no_repeat,
max_legs, allow_empty``). A planner for another domain swaps this module. :class:`Problem` binds a
layout, physics, rules and horizon to the arrays the kernels take.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from walker import physics, rules
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.layout import CX, LAG  # noqa: F401  (LAG re-exported: planners read the lag from here)
from walker.params import PRM_P_SWITCH, WalkerParams
from walker.rules import NO_LEGAL_COMMAND  # noqa: F401  (re-exported: "no legal command" for the planners)
from gait_search.rng import uniform

NO_COMMAND = 0  # the empty command, and the previous command at the start of a walk


@njit(cache=True, inline="always")
def domain_execute(s, command, draws, prm):
    """Advance ``s`` in place by ``command``, each commanded toggle decided by its uniform in
    ``draws`` (the world's: :func:`walker.commands.toggle_draws`); returns the step's reward (the x-gain)."""
    return physics.step_command_inplace(s, command, draws, prm)


@njit(cache=True, inline="always")
def domain_step(s, command, prm, rng, draws):
    """:func:`domain_execute` inside a search: failed toggles are drawn from the planner's ``rng``
    (:func:`walker.rules.toggle_draw_count` uniforms, only when ``p_switch < 1``) into the scratch
    ``draws`` ((N,) float64). With ``p_switch >= 1`` (the searches' hottest call) nothing is drawn:
    the step's entries are zeroed (a chance node may have left a failed toggle's mark there), so
    every toggle succeeds."""
    reliable = prm[PRM_P_SWITCH] >= 1.0
    for j in range(rules.toggle_draw_count(command)):
        draws[j] = 0.0 if reliable else uniform(rng)
    return physics.step_command_inplace(s, command, draws, prm)


@njit(cache=True, inline="always")
def domain_n_legs(s):
    """How many legs (cirri) the walker of state vector ``s`` has."""
    return physics.n_cirri_of(s.shape[0])


@njit(cache=True, inline="always")
def domain_progress(s):
    """The objective's running value at ``s``: the centre's x (the plan's objective is its gain)."""
    return s[CX]


@njit(cache=True, inline="always")
def domain_legal_commands(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, out):
    """Every legal command at ``s`` into ``out`` (by size, then leg order: one leg per step lists
    the legal legs in leg order); returns how many."""
    n = domain_n_legs(s)
    return rules.legal_commands_into(physics.gait_state_of(s), n, previous_command, min_attached, no_repeat,
                                     max_legs, allow_empty, out)


@njit(cache=True, inline="always")
def domain_is_legal(s, command, previous_command, min_attached, no_repeat, max_legs, allow_empty):
    """Whether ``command`` may be given at ``s`` after ``previous_command`` (:func:`walker.rules.command_legal`)."""
    return rules.command_legal(physics.gait_state_of(s), domain_n_legs(s), command, previous_command, min_attached,
                               no_repeat, max_legs, allow_empty)


@njit(cache=True, inline="always")
def domain_legal_count(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom):
    """How many commands are legal at ``s``, counted without listing them
    (:func:`walker.rules.legal_count`; ``binom`` its table)."""
    return rules.legal_count(physics.gait_state_of(s), domain_n_legs(s), previous_command, min_attached, no_repeat,
                             max_legs, allow_empty, binom)


@njit(cache=True, inline="always")
def domain_best_command(s, keys, previous_command, min_attached, no_repeat, max_legs, allow_empty):
    """The legal command at ``s`` with the largest sum of its legs' ``keys`` (N,), or ``NO_LEGAL_COMMAND``
    (:func:`walker.rules.best_subset`)."""
    return rules.best_subset(physics.gait_state_of(s), keys, previous_command, min_attached, no_repeat, max_legs,
                             allow_empty)


@njit(cache=True, inline="always")
def domain_committed(s, prm, horizon):
    """x-gain of the next ``min(horizon, LAG)`` steps, which no command can change any more."""
    return physics.committed_gain(s, prm, horizon)


@njit(cache=True, inline="always")
def domain_committed_advance(s, prm, horizon):
    """:func:`domain_committed` of a scratch state, which it advances (no copy: scoring children)."""
    return physics.advance_committed(s, prm, horizon)


@dataclass(frozen=True)
class Problem:
    """A gait-search problem: layout, physics, rules and horizon, bound to kernel arrays.

    Attributes:
        geometry: the layout of the cirri (:class:`walker.geometry.Geometry`).
        params: the physics (:class:`walker.params.WalkerParams`).
        rules: the gait rules every command must obey (:class:`walker.gait.GaitRules`).
        steps: horizon T (number of commands); the objective is ``c.x(T) - c.x(0)``.
        previous_command: the command given just before the first step (``NO_COMMAND``: none); the
            no-repeat rule holds against it, so a planner asked to go on from the middle of a walk
            (the playground's Suggest) starts where the walk is.
    """

    geometry: Geometry
    params: WalkerParams
    rules: GaitRules
    steps: int
    previous_command: int = NO_COMMAND

    @staticmethod
    def make(steps: int, geometry: Geometry | None = None, params: WalkerParams | None = None,
             rules: GaitRules | None = None) -> "Problem":
        return Problem(geometry or default_geometry(), params or WalkerParams(), rules or GaitRules(), int(steps))

    @property
    def n_cirri(self) -> int:
        return self.geometry.n_cirri

    def kernel_params(self) -> np.ndarray:
        return self.params.kernel_vector(self.geometry.span)

    def reliable_kernel_params(self) -> np.ndarray:
        """The kernel parameters with every toggle succeeding: the likely outcome planners plan for
        when ``p_switch < 1`` (they execute with the world's draws, then plan again)."""
        prm = self.kernel_params()
        prm[PRM_P_SWITCH] = 1.0
        return prm

    def initial_state(self) -> np.ndarray:
        return physics.initial_state(self.geometry.bases)

