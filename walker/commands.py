"""Joint commands: several cirri toggled in one step ([joint commands](../gait-rules.md#joint-commands)).

A *command* is a set of legs, possibly empty, written as an N-bit mask with the gait state's
convention (leg 1 the most significant bit), so a successful command takes gait state ``g`` to
``g ^ command``. In part 5 of [a step](../model.md#one-step) every commanded leg toggles, in leg
order, each with its own draw (success when ``u < p_switch``); in part 6 rule ``commanded`` tests
every commanded cirrus. A one-leg command is exactly :func:`walker.physics.step_inplace`.

Draws: a step consumes one uniform per commanded leg, in leg order, and at least one (an empty
or a one-leg command consumes exactly one). One-leg gaits therefore draw exactly what they
always drew, and with ``p_switch = 1`` nothing is drawn.

The gait rules on commands are :mod:`walker.rules` (settings: :class:`walker.gait.GaitRules`);
``max_legs = 1`` is the study's problem exactly.

>>> parse_commands("5+6+7,4,0,1+2", 14) == [legs_mask([5, 6, 7], 14), legs_mask([4], 14), 0, legs_mask([1, 2], 14)]
True
>>> format_command(legs_mask([1, 2, 5], 14), 14)
'leg1+leg2+leg5'
"""

from __future__ import annotations

import numpy as np

from walker.errors import WalkerInputError
from walker.gait import leg_bit  # the gait state's bit of a leg: a command uses the same bits

NO_COMMAND = 0
NONE_WORDS = ("0", "-", "none")  # how a step without a command is written in --legs


def legs_mask(legs, n: int) -> int:
    """1-based legs -> command bitmask (a repeated leg is an error, not a double toggle)."""
    mask = 0
    for leg in legs:
        leg = int(leg)
        if not 1 <= leg <= n:
            raise WalkerInputError(f"leg {leg} does not exist (legs are 1..{n})")
        if mask & leg_bit(leg, n):
            raise WalkerInputError(f"leg {leg} appears twice in one command")
        mask |= leg_bit(leg, n)
    return mask


def command_legs(command: int, n: int) -> list[int]:
    """Command bitmask -> its 1-based legs, in leg order."""
    return [leg for leg in range(1, n + 1) if command & leg_bit(leg, n)]


def format_command(command: int, n: int) -> str:
    """``leg1+leg2+leg5``, or ``none`` for the empty command (``sequence.txt``'s ``Action:`` field)."""
    legs = command_legs(command, n)
    return "+".join(f"leg{leg}" for leg in legs) if legs else "none"


def parse_commands(text: str, n: int, what: str = "--legs") -> list[int]:
    """``"5+6+7,4,0,1+2"`` -> command bitmasks: ``,`` (or white space) separates steps, ``+`` joins the
    legs of one step, ``0``/``-``/``none`` is a step without a command. An empty field (``12,,3``,
    ``,12``) is refused: it is a typo, not a command. One trailing comma is allowed (``12,3,``, as
    files written one line per group of steps end), like the one-leg lists always allowed it."""
    fields = text.replace(",", " , ").split()
    steps, expect_value = [], True
    for token in fields:
        if token == ",":
            if expect_value:
                raise WalkerInputError(f"{what}: empty step in {text.strip()!r} (use 0 or - for a step "
                                       "without a command)")
            expect_value = True
            continue
        steps.append(_parse_step(token, n, what))
        expect_value = False
    if steps and expect_value and not text.rstrip().endswith(","):
        raise WalkerInputError(f"{what}: empty step at the end of {text.strip()!r}")
    if not steps:
        raise WalkerInputError(f"{what}: no command given")
    return steps


def _parse_step(token: str, n: int, what: str) -> int:
    if token.lower() in NONE_WORDS:
        return NO_COMMAND
    legs = []
    for part in token.split("+"):
        if not part:
            raise WalkerInputError(f"{what}: {token!r} has an empty leg between '+' signs")
        try:
            legs.append(int(part))
        except ValueError:
            raise WalkerInputError(f"{what}: {part!r} is not an integer (a leg number)") from None
    if 0 in legs:
        raise WalkerInputError(f"{what}: {token!r} joins 0 (no command) with legs")
    try:
        return legs_mask(legs, n)
    except WalkerInputError as exc:
        raise WalkerInputError(f"{what}: {exc}") from None


def commands_from_legs(legs, n: int) -> list[int]:
    """One-leg commands (1-based legs, 0 = none) -> command bitmasks."""
    return [legs_mask([leg], n) if int(leg) else NO_COMMAND for leg in legs]


def commands_as_lists(commands, n: int) -> list[list[int]]:
    """Command bitmasks -> a list per step of its 1-based legs (``[]`` for none): the JSON form."""
    return [command_legs(int(c), n) for c in commands]


def commands_from_lists(lists, n: int, what: str = "commands") -> list[int]:
    """The JSON form (a list per step of 1-based legs) -> command bitmasks, checked."""
    if not isinstance(lists, list):
        raise WalkerInputError(f"{what} must be a list with one list of legs per step")
    out = []
    for t, legs in enumerate(lists):
        if not isinstance(legs, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in legs):
            raise WalkerInputError(f"{what}: step {t} must be a list of integer legs")
        try:
            out.append(legs_mask(legs, n))
        except WalkerInputError as exc:
            raise WalkerInputError(f"{what}: step {t}: {exc}") from None
    return out


def one_leg_view(commands, n: int, allow_empty: bool = False) -> list[int] | None:
    """The 1-based leg of every step when each command is exactly one leg (or, with
    ``allow_empty``, at most one: 0 for none); ``None`` when some command is not."""
    legs = []
    for c in commands:
        c = int(c)
        if c == NO_COMMAND and allow_empty:
            legs.append(0)
        elif c and not c & (c - 1):
            legs.append(n - c.bit_length() + 1)
        else:
            return None
    return legs


def step_legs(commands, n: int) -> np.ndarray:
    """The 1-based leg of each step whose command is exactly one leg, 0 for the others (several legs or
    none): the ``legs`` of a joint plan's :class:`walker.model.Trajectory`."""
    commands = np.asarray(commands, np.int64).reshape(-1)
    one_leg = np.bitwise_count(commands) == 1
    highest = np.zeros(commands.shape[0], np.int64)  # bit index of a one-leg command: leg = n - index
    highest[one_leg] = np.log2(commands[one_leg]).astype(np.int64)  # exact for powers of two
    return np.where(one_leg, n - highest, 0)


def toggle_draws(p_switch: float, commands, rng) -> list:
    """The uniforms of each step's toggles, from ``rng``: the one draw rule,
    :func:`walker.rules.toggle_draw_count` of them per step (one per commanded leg, in leg order,
    and at least one). A toggle succeeds when its uniform is below ``p_switch``.

    Drawn in one call, so the stream is the same whether a caller draws step by step or at once;
    with ``p_switch >= 1`` nothing is drawn and every uniform is zero.
    """
    flat, starts = toggle_draws_flat(p_switch, commands, rng)
    return [flat[starts[t]:starts[t + 1]] for t in range(len(starts) - 1)]


def toggle_draws_flat(p_switch: float, commands, rng):
    """:func:`toggle_draws` as one array and the (T+1,) offsets of each step's uniforms in it."""
    from walker.model import toggle_uniforms

    counts = np.maximum(1, np.bitwise_count(np.asarray(commands, np.int64).reshape(-1)))  # toggle_draw_count
    starts = np.zeros(counts.shape[0] + 1, np.int64)
    np.cumsum(counts, out=starts[1:])
    return np.asarray(toggle_uniforms(rng, p_switch, int(starts[-1])), np.float64), starts


class ToggleStream:
    """The world's toggle draws of a walk given one step at a time: :func:`toggle_draws` of each
    step's command, in order, read from ``rng`` in chunks (the same uniforms as drawn step by step or
    at once: a generator's draws do not depend on how they are grouped). For planners that choose
    each command after the previous one was executed; ``take(command)`` costs no more than a slice.
    """

    CHUNK = 4096  # uniforms drawn per refill

    def __init__(self, p_switch: float, rng):
        from walker.model import toggle_uniforms
        from walker.rules import toggle_draw_count  # numba: loaded with the first planner, not at import

        self.p_switch, self.rng, self._count, self._uniforms = p_switch, rng, toggle_draw_count, toggle_uniforms
        self.buffer, self.used = np.zeros(0), 0  # the uniforms drawn so far, and how many of them were taken

    def reserve(self, count: int) -> None:
        """Make sure ``count`` more uniforms are drawn (``buffer[used:]``), for a kernel that takes
        them itself and moves ``used`` on."""
        if self.used + count > self.buffer.shape[0]:
            fresh = np.asarray(self._uniforms(self.rng, self.p_switch, max(self.CHUNK, count)), np.float64)
            self.buffer, self.used = np.concatenate([self.buffer[self.used:], fresh]), 0

    def take(self, command: int) -> np.ndarray:
        """The uniforms of one step with ``command`` (:func:`walker.rules.toggle_draw_count` of them)."""
        k = self._count(command)
        if self.used + k > self.buffer.shape[0]:
            self.reserve(k)
        used = self.used
        self.used = used + k
        return self.buffer[used:used + k]


def simulate_commands(commands, geometry=None, params=None, seed=None):
    """Simulate joint commands (bitmasks) from the initial state: the (T+1, S) states, row 0 the start.

    No gait rules are applied (the simulator executes any command). With one-leg commands this
    gives exactly :func:`walker.model.simulate_states` of the same legs.
    """
    from walker import physics
    from walker.model import Walker

    w = Walker(geometry, params, seed)
    try:
        commands = np.asarray(commands, np.int64).reshape(-1)
    except OverflowError:
        raise WalkerInputError(f"a command is not a set of legs 1..{w.n_cirri}") from None
    full = (1 << w.n_cirri) - 1
    bad = (commands < 0) | (commands > full)
    if bad.any():
        raise WalkerInputError(f"command {int(commands[bad][0])} is not a set of legs 1..{w.n_cirri}")
    draws, starts = toggle_draws_flat(w.params.p_switch, commands, w.rng)
    out = np.empty((len(commands) + 1, w.state.shape[0]))
    physics.walk_commands(w.state, commands, draws, starts, w.prm, out)
    return out
