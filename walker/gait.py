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
rules themselves are one numba kernel, :func:`walker.physics.legal_actions_into`, which this
module calls (numba loads on the first mask asked for, not at import). Legs are 1-based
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
    """The gait rules planners obey (the simulator itself never refuses a command).

    Attributes:
        min_attached: at least this many cirri stay attached after every action (0 = off).
        no_repeat: the same leg is not commanded twice in a row (for joint commands: a command
            shares no leg with the previous one).
        max_legs: at most this many legs per command (joint commands, :mod:`walker.commands`);
            1 is the study's problem, where every command is one leg. With ``max_legs > 1`` the
            empty command is legal too, so no state is a dead end.
    """

    min_attached: int = 3
    no_repeat: bool = True
    max_legs: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.min_attached, int) or self.min_attached < 0:
            raise WalkerInputError(f"min_attached must be a non-negative integer, not {self.min_attached!r}")
        if not isinstance(self.max_legs, int) or self.max_legs < 1:
            raise WalkerInputError(f"max_legs must be a positive integer, not {self.max_legs!r}")

    @property
    def joint(self) -> bool:
        """Whether commands may hold several legs (or none)."""
        return self.max_legs > 1

    def legal_mask(self, gait_state: int, previous_leg: int | None, n_cirri: int) -> tuple[bool, ...]:
        """Legal toggles: entry ``k`` is True when leg ``k + 1`` may be commanded now.

        ``previous_leg`` is the 1-based leg commanded last (``None`` or 0 at the start or after a
        no-op).
        """
        return _cached_mask(gait_state, previous_leg or 0, n_cirri, self.min_attached, self.no_repeat)

    def is_legal(self, gait_state: int, previous_leg: int | None, leg: int, n_cirri: int) -> bool:
        return self.legal_mask(gait_state, previous_leg, n_cirri)[leg - 1]

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def none() -> GaitRules:
        """No rules at all."""
        return GaitRules(0, False)


@lru_cache(maxsize=1 << 16)
def _cached_mask(gait_state: int, previous_leg: int, n_cirri: int, min_attached: int,
                 no_repeat: bool) -> tuple[bool, ...]:
    """:func:`walker.physics.legal_actions_into` for a 1-based ``previous_leg`` (0 = none), as a tuple."""
    from walker.physics import legal_actions_into  # numba: loaded on first use, not at import

    out = np.zeros(n_cirri, dtype=np.bool_)
    legal_actions_into(gait_state, n_cirri, previous_leg - 1, min_attached, no_repeat, out)
    return tuple(out.tolist())
