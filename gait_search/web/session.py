"""The playground's walker: one cell stepped one command at a time, with undo, redo and export.

Every step is the project's own simulator: :func:`walker.physics.step_command_inplace` with the
uniforms of :func:`walker.commands.toggle_draws` drawn from one generator seeded by ``seed``, step
by step. That is the stream :func:`walker.commands.simulate_commands` draws at once, so the
session after commands ``c1..ct`` is bit for bit ``walker simulate --legs c1,..,ct --seed S``.
Undo puts back the state *and* the generator, so a sequence edited by undo replays the same way.

The gait rules are :class:`walker.gait.GaitRules` (``is_legal`` / ``why_illegal``); this module
only adds which cirri the page may still add to a partly chosen command (:meth:`Session.mask`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walker import layout
from walker.errors import WalkerInputError

MAX_STEPS = 100_000  # a session refuses to grow past this many steps (the viewer's bound)


@dataclass
class _Step:
    """One step taken: the command, the legs whose toggle failed, and what undo puts back."""

    command: int
    failed: tuple[int, ...]
    state: np.ndarray  # the state after the step
    rng_before: dict  # the generator before the step's draws


@dataclass
class Session:
    """The walker of one playground.

    Args:
        geometry: the layout of the cell on the page.
        params: its model parameters.
        rules: the gait rules the page obeys.
        seed: the seed of the failed toggles (``p_switch < 1``); shown on the page.
        planner: the registered planner that Suggest and Auto ask (:mod:`gait_search.registry`).
        planner_settings: its settings (names -> values), default its defaults.
        geometry_file: the layout file given on the command line (for the export line).
        export_root: where exported result folders go (default ``outputs/``).
        horizon: the steps a planner plans ahead for Suggest (its first command is the suggestion).
    """

    geometry: object
    params: object
    rules: object
    seed: int = 0
    planner: str = "mcts"
    planner_settings: dict = field(default_factory=dict)
    geometry_file: str | None = None
    export_root: str | None = None
    horizon: int = 20

    def __post_init__(self) -> None:
        from walker.model import Walker

        self.n = self.geometry.n_cirri
        self.lock = threading.RLock()
        self._walker = Walker(self.geometry, self.params, self.seed)
        self._initial = self._walker.initial_state()
        self._rng0 = self._walker.rng.bit_generator.state
        self.history: list[_Step] = []
        self.redo_stack: list[int] = []

    # -- state -----------------------------------------------------------------------------------
    @property
    def steps(self) -> int:
        return len(self.history)

    @property
    def state(self) -> np.ndarray:
        return self.history[-1].state if self.history else self._initial

    @property
    def commands(self) -> list[int]:
        return [s.command for s in self.history]

    @property
    def previous_command(self) -> int:
        return self.history[-1].command if self.history else 0

    def gait_state(self, state=None) -> int:
        from walker.gait import encode

        s = self.state if state is None else state
        return encode(layout.block(s, layout.MODE, self.n) != 0.0)

    def legs_command(self, legs, what: str = "legs") -> int:
        """A list of 1-based legs -> the command bitmask; a bad list raises WalkerInputError."""
        from walker.commands import legs_mask

        if not isinstance(legs, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in legs):
            raise WalkerInputError(f"{what} must be a list of integer legs (1..{self.n})")
        if len(legs) > self.n:
            raise WalkerInputError(f"{what}: {len(legs)} legs, the layout has {self.n}")
        try:
            return legs_mask(legs, self.n)
        except WalkerInputError as exc:
            raise WalkerInputError(f"{what}: {exc}") from None

    # -- commanding ------------------------------------------------------------------------------
    def why_illegal(self, command: int) -> str | None:
        return self.rules.why_illegal(self.gait_state(), command, self.previous_command, self.n)

    def command(self, legs) -> tuple[bool, str | None]:
        """Step with the command of ``legs`` if the rules allow it: ``(True, None)``, or
        ``(False, reason)`` and nothing changes."""
        with self.lock:
            command = self.legs_command(legs)
            reason = self.why_illegal(command)
            if reason is None and self.steps >= MAX_STEPS:
                reason = f"the playground holds at most {MAX_STEPS} steps"
            if reason is not None:
                return False, reason
            self._step(command)
            self.redo_stack.clear()
            return True, None

    def _step(self, command: int) -> None:
        from walker import physics
        from walker.commands import command_legs, toggle_draws

        rng = self._walker.rng
        before = rng.bit_generator.state
        draws = np.asarray(toggle_draws(self.params.p_switch, [command], rng)[0], dtype=np.float64)
        s = self.state.copy()
        physics.step_command_inplace(s, np.int64(command), draws, self._walker.prm)
        legs = command_legs(command, self.n)
        failed = tuple(leg for leg, u in zip(legs, draws) if not u < self.params.p_switch)
        self.history.append(_Step(command, failed, s, before))

    def undo(self) -> bool:
        with self.lock:
            if not self.history:
                return False
            last = self.history.pop()
            self._walker.rng.bit_generator.state = last.rng_before
            self.redo_stack.append(last.command)
            return True

    def redo(self) -> bool:
        with self.lock:
            if not self.redo_stack:
                return False
            self._step(self.redo_stack.pop())
            return True

    def reset(self) -> None:
        with self.lock:
            self.history.clear()
            self.redo_stack.clear()
            self._walker.rng.bit_generator.state = self._rng0

    def goto(self, step: int) -> None:
        """Undo or redo until ``step`` steps are taken (within what undo and redo can reach)."""
        with self.lock:
            if not 0 <= step <= self.steps + len(self.redo_stack):
                raise WalkerInputError(f"step must be 0..{self.steps + len(self.redo_stack)}, not {step}")
            while self.steps > step:
                self.undo()
            while self.steps < step:
                self.redo()

    # -- what the page shows ----------------------------------------------------------------------
    def record(self, t: int | None = None) -> dict:
        """Step ``t`` (default: the current one) as the page draws it; the state vector's own
        bases and tips (nothing is reconstructed)."""
        from walker.commands import command_legs

        t = self.steps if t is None else t
        s = self.history[t - 1].state if t else self._initial
        n = self.n
        c0 = self._initial
        rec = {
            "step": t,
            "x": float(s[layout.CX]), "y": float(s[layout.CY]), "theta": float(s[layout.THETA]),
            "distance": float(s[layout.CX] - c0[layout.CX]),
            "modes": [int(v != 0.0) for v in layout.block(s, layout.MODE, n)],
            "commanded": command_legs(self.history[t - 1].command, n) if t else [],
            "failed": list(self.history[t - 1].failed) if t else [],
            "bases": np.column_stack([layout.block(s, layout.BASE_X, n),
                                      layout.block(s, layout.BASE_Y, n)]).tolist(),
            "tips": np.column_stack([layout.block(s, layout.TIP_X, n),
                                     layout.block(s, layout.TIP_Y, n)]).tolist(),
        }
        return rec

    def mask(self, selection=()) -> dict:
        """Which cirri the page may add to the partly chosen command ``selection`` (1-based legs):
        ``legs[i]`` is ``None`` when leg ``i + 1`` may be clicked, else the rules' reason; and
        ``command``, the reason the selection itself may not be stepped (``None``: it may).

        A leg may be added when some legal command holds the selection and it: the rules'
        reason for ``selection + leg`` stands unless attaching more moving legs (room permitting)
        would lift it. With ``max_legs = 1`` that is exactly :meth:`GaitRules.legal_mask`."""
        from walker.rules import allowed_legs, popcount

        with self.lock:
            selected = self.legs_command(list(selection), "selection")
            g, prev, n, rules = self.gait_state(), self.previous_command, self.n, self.rules
            allowed = int(allowed_legs(n, prev, rules.no_repeat))
            attached = n - int(popcount(g))
            out = []
            for i in range(n):
                bit = 1 << (n - 1 - i)
                if selected & bit:
                    out.append(None)  # chosen: it can always be taken out again
                    continue
                c = selected | bit
                reason = rules.why_illegal(g, c, prev, n)
                if reason is not None and not c & ~allowed and popcount(c) <= rules.max_legs:
                    attaches = int(popcount(c & g))
                    room = rules.max_legs - int(popcount(c))
                    can_attach = int(popcount(allowed & g & ~c))
                    after = attached - (int(popcount(c)) - attaches) + attaches + min(room, can_attach)
                    if after >= rules.min_attached:
                        reason = None
                out.append(reason)
            return {"legs": out, "command": rules.why_illegal(g, selected, prev, n),
                    "stuck": self.legal_count() == 0}

    def legal_count(self) -> float:
        """How many legal commands the current state has (0: the walker is stuck)."""
        from walker.rules import binomial_table, legal_count

        return float(legal_count(self.gait_state(), self.n, self.previous_command, *self.rules.kernel_args,
                                 binomial_table(self.n)))

    def summary(self) -> dict:
        """The settings the page shows (rules, physics, seed, planner)."""
        return {"rules": self.rules.to_dict(), "params": self.params.to_dict(), "seed": self.seed,
                "p_switch": self.params.p_switch, "planner": self.planner, "max_steps": MAX_STEPS,
                "geometry_file": self.geometry_file}

    # -- export ------------------------------------------------------------------------------------
    def legs_text(self) -> str:
        """The commands so far in ``--legs`` form: ``12,3,5+6,0``."""
        from walker.commands import command_legs

        return ",".join("+".join(map(str, command_legs(c, self.n))) or "0" for c in self.commands)

    def export_line(self) -> str:
        """The ``walker simulate`` line that replays the session (the options that differ from the
        defaults, the seed when toggles may fail)."""
        import shlex

        from walker.params import WalkerParams

        if not self.history:
            raise WalkerInputError("nothing to export: no step taken yet")
        parts = ["walker", "simulate", "--legs", self.legs_text()]
        if self.geometry_file:
            parts += ["--geometry", self.geometry_file]
        default = WalkerParams()
        for name in ("eta", "spring_constant", "cirrus_force", "detachment_length", "detachment", "p_switch"):
            value = getattr(self.params, name)
            if value != getattr(default, name):
                parts += ["--" + name.replace("_", "-"), f"{value:g}" if isinstance(value, float) else str(value)]
        if self.params.p_switch < 1.0:
            parts += ["--seed", str(self.seed)]
        return " ".join(shlex.quote(p) for p in parts)

    def export_result(self) -> Path:
        """Write the session as a result folder (the planners' writer, :func:`gait_search.results.
        write_plan`), which ``walker view``, ``walker analyze`` and ``walker render`` read; returns
        a new folder under :attr:`export_root` (``outputs/``), never one holding a previous run."""
        from gait_search.domain import Problem
        from gait_search.naming import folder_name
        from gait_search.plan import execute
        from gait_search.results import DEFAULT_OUTPUT_ROOT, prepare_out_dir, write_plan

        with self.lock:
            if not self.history:
                raise WalkerInputError("nothing to export: no step taken yet")
            commands = self.commands
            name = folder_name("playground", self.geometry, self.rules, f"steps{len(commands)}", f"seed{self.seed}")
            root = Path(self.export_root) if self.export_root else DEFAULT_OUTPUT_ROOT
            folder, k = root / name, 1
            while (folder / "result.json").exists():
                k += 1
                folder = root / f"{name}-{k}"
            folder = prepare_out_dir(folder, name)
            problem = Problem(self.geometry, self.params, self.rules, len(commands))
            plan = execute(problem, "playground", {"source": "walker playground"}, commands, self.seed, 0.0)
            write_plan(plan, folder, animation=False)
            return folder
