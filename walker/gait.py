"""Gait states: the cirrus modes as an integer bitmask, transitions and the gait rules.

Mode 0 = attached to the substrate, 1 = free and moving. The gait state packs the N modes into
an integer with **leg 1 as the most significant bit**:

>>> encode([0, 1, 1, 0, 0, 1, 0, 0, 0, 0, 1, 0, 1, 1])
6411
>>> toggle(6411, 4, 14)
7435
>>> decode(7435, 14)
[0, 1, 1, 1, 0, 1, 0, 0, 0, 0, 1, 0, 1, 1]

Transitions and legal-action masks depend only on the bitmask (and, for the no-repeat rule, the
previous command); they are computed on demand and cached instead of tabulated (2^N x N). The
rules themselves are the numba kernels of :mod:`walker.rules`, which this module calls (numba
loads on the first mask asked for, not at import). Legs are 1-based
everywhere in this module's public functions.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from walker.errors import WalkerInputError


def encode(modes) -> int:
    """Mode vector (leg 1 first) -> gait state."""
    state = 0
    for m in modes:
        state = (state << 1) | (1 if m else 0)
    return state


def decode(gait_state: int, n_cirri: int) -> list[int]:
    """Gait state -> mode vector of length ``n_cirri`` (leg 1 first)."""
    if not 0 <= gait_state < (1 << n_cirri):
        raise WalkerInputError(f"gait state {gait_state} is outside 0..2^{n_cirri}-1")
    return [(gait_state >> (n_cirri - 1 - i)) & 1 for i in range(n_cirri)]


def leg_bit(leg: int, n_cirri: int) -> int:
    """The bit of 1-based ``leg`` in a gait state."""
    return 1 << (n_cirri - leg)


@lru_cache(maxsize=1 << 16)
def toggle(gait_state: int, leg: int, n_cirri: int) -> int:
    """Transition: the gait state after commanding 1-based ``leg`` (a successful toggle)."""
    if not 1 <= leg <= n_cirri:
        raise WalkerInputError(f"leg {leg} does not exist (legs are 1..{n_cirri})")
    return gait_state ^ leg_bit(leg, n_cirri)


def n_attached(gait_state: int, n_cirri: int) -> int:
    return n_cirri - gait_state.bit_count()


@dataclass(frozen=True)
class GaitRules:
    """The gait rules planners and the environment obey (the simulator itself never refuses a command).

    A command is a set of legs (an N-bit mask, :mod:`walker.commands`); the rules are one numba
    implementation, :mod:`walker.rules`, and this class only holds their settings.

    Attributes:
        min_attached: at least this many cirri stay attached after every command (0 = off).
        no_repeat: a command shares no leg with the previous one (one leg per step: the same leg is
            not commanded twice in a row).
        max_legs: at most this many legs per command; 1 is the study's problem, one cirrus per step.
        allow_empty: whether a step may command no leg at all. ``None`` (the default) means
            ``max_legs > 1``, so that no state of a joint walker is a dead end while the study's
            problem keeps one command per step.
    """

    min_attached: int = 3
    no_repeat: bool = True
    max_legs: int = 1
    allow_empty: bool | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.min_attached, int) or self.min_attached < 0:
            raise WalkerInputError(f"min_attached must be a non-negative integer, not {self.min_attached!r}")
        if not isinstance(self.max_legs, int) or self.max_legs < 1:
            raise WalkerInputError(f"max_legs must be a positive integer, not {self.max_legs!r}")
        if self.allow_empty is None:
            object.__setattr__(self, "allow_empty", self.empty_by_default)
        elif not isinstance(self.allow_empty, bool):
            raise WalkerInputError(f"allow_empty must be true or false, not {self.allow_empty!r}")

    @property
    def one_leg(self) -> bool:
        """One leg per command (``max_legs == 1``, the study's problem): the one test of the cap. What
        follows from it is a default made here (:attr:`empty_by_default`), the env's action space
        (``walker.env.core.action_space_for``, which the DQN's head follows) and the beam's default
        width (``gait_search.configs.BeamConfig``)."""
        return self.max_legs == 1

    @property
    def empty_by_default(self) -> bool:
        """``allow_empty``'s default, the one place it is stated: a step may be empty when it may hold
        several legs (no joint state is then a dead end), while one leg per step commands every step."""
        return not self.one_leg

    @property
    def kernel_args(self) -> tuple:
        """``(min_attached, no_repeat, max_legs, allow_empty)``: the rules as the kernels of
        :mod:`walker.rules` take them."""
        return self.min_attached, self.no_repeat, self.max_legs, self.allow_empty

    def is_legal(self, gait_state: int, command: int, previous_command: int, n_cirri: int) -> bool:
        """Whether ``command`` (a bitmask) may be given in ``gait_state`` after ``previous_command``
        (0 at the start or after an empty step)."""
        from walker.rules import command_legal  # numba: loaded on first use, not at import

        return bool(command_legal(int(gait_state), n_cirri, int(command), int(previous_command), *self.kernel_args))

    def why_illegal(self, gait_state: int, command: int, previous_command: int, n_cirri: int) -> str | None:
        """Why ``command`` may not be given (a short phrase: ``"would leave 2 attached"``,
        ``"commanded last step"``, ``"more than 1 leg"``), or ``None`` when it is legal: the same
        tests as :meth:`is_legal`, in its order, from the pieces of :mod:`walker.rules`."""
        from walker.rules import allowed_legs, popcount, sizes_legal  # numba: loaded on first use

        g, c, prev = int(gait_state), int(command), int(previous_command)
        if c & ~int(allowed_legs(n_cirri, prev, self.no_repeat)):
            return "commanded last step"
        size = int(popcount(c))
        attaches = int(popcount(c & g))
        releases = size - attaches
        attached = n_cirri - int(popcount(g))
        if sizes_legal(releases, attaches, attached, self.min_attached, self.max_legs, self.allow_empty):
            return None
        if size > self.max_legs:
            return f"more than {self.max_legs} leg{'s' if self.max_legs != 1 else ''}"
        if size == 0 and not self.allow_empty:
            return "no leg commanded (the empty command is not allowed)"
        return f"would leave {attached - releases + attaches} attached (at least {self.min_attached} must stay)"

    def legal_mask(self, gait_state: int, previous_command: int, n_cirri: int) -> tuple[bool, ...]:
        """The one-leg view: entry ``k`` is True when the one-leg command of leg ``k + 1`` is legal."""
        return _cached_mask(int(gait_state), int(previous_command), n_cirri, *self.kernel_args)

    def legal_commands(self, gait_state: int, previous_command: int, n_cirri: int) -> list[int]:
        """Every legal command (bitmasks) by size, then in leg order (:func:`walker.rules.legal_commands_into`)."""
        from walker.rules import binomial_table, legal_commands_into, legal_count

        total = legal_count(int(gait_state), n_cirri, int(previous_command), *self.kernel_args, binomial_table(n_cirri))
        out = np.empty(max(1, int(total)), np.int64)
        count = legal_commands_into(int(gait_state), n_cirri, int(previous_command), *self.kernel_args, out)
        return out[:count].tolist()

    def to_dict(self) -> dict:
        """The rules as recorded in result files; ``allow_empty`` only where it is not its default."""
        out = asdict(self)
        if self.allow_empty == self.empty_by_default:
            del out["allow_empty"]
        return out

    @staticmethod
    def none(max_legs: int = 1) -> GaitRules:
        """No rules at all (but the cap on legs per command)."""
        return GaitRules(0, False, max_legs)


@lru_cache(maxsize=1 << 16)
def _cached_mask(gait_state: int, previous_command: int, n_cirri: int, min_attached: int, no_repeat: bool,
                 max_legs: int, allow_empty: bool) -> tuple[bool, ...]:
    from walker.rules import one_leg_mask_into  # numba: loaded on first use, not at import

    out = np.zeros(n_cirri, dtype=np.bool_)
    one_leg_mask_into(gait_state, n_cirri, previous_command, min_attached, no_repeat, max_legs, allow_empty, out)
    return tuple(out.tolist())
