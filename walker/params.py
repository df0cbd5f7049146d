"""Model parameters (defaults = the gait-search study's)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from walker.errors import WalkerInputError

DETACHMENT_RULES = ("commanded", "all")

# Layout of the float64 parameter vector that the numba kernels take (see ``WalkerParams.kernel_vector``).
PRM_ETA, PRM_ETA_ROT, PRM_SPRING, PRM_FORCE, PRM_DETACH, PRM_RULE_ALL, PRM_P_SWITCH, PRM_P10, PRM_P01 = range(9)
N_PRM = 9
MAX_STEP = 1e100  # the largest first-step displacement check_model accepts: far from overflow, far beyond sense


@dataclass(frozen=True)
class WalkerParams:
    """Physical and stochastic parameters of the cirrus walker.

    Attributes:
        eta: translational friction; a step's displacement is ``force / eta``.
        spring_constant: Hooke constant of an attached, stretched cirrus.
        cirrus_force: propulsive force of a moving cirrus, along the heading.
        detachment_length: stretch beyond which an attached cirrus lets go.
        detachment: stretch-release rule, ``"commanded"`` (the study's: only the commanded cirrus
            is tested) or ``"all"`` (Larson's noisy walker: every attached cirrus, in index order).
        p_switch: probability that a commanded toggle succeeds.
        p10: noisy walker, probability per step that a moving cirrus attaches.
        p01: noisy walker, probability per step that an attached cirrus lets go.
    """

    eta: float = 20.0
    spring_constant: float = 2.0
    cirrus_force: float = 1.0
    detachment_length: float = 0.5
    detachment: str = "commanded"
    p_switch: float = 1.0
    p10: float = 0.3
    p01: float = 0.15

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "detachment":
                if value not in DETACHMENT_RULES:
                    raise WalkerInputError(f"detachment rule must be one of {', '.join(DETACHMENT_RULES)}, not {value!r}")
                continue
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise WalkerInputError(f"{f.name} must be a number, not {value!r}") from None
            if not math.isfinite(value):
                raise WalkerInputError(f"{f.name} must be finite, not {value}")
            object.__setattr__(self, f.name, value)
        if self.eta <= 0:
            raise WalkerInputError(f"eta must be > 0, not {self.eta}")
        for name in ("spring_constant", "cirrus_force", "detachment_length"):
            if getattr(self, name) < 0:
                raise WalkerInputError(f"{name} must be >= 0, not {getattr(self, name)}")
        for name in ("p_switch", "p10", "p01"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise WalkerInputError(f"{name} is a probability and must lie in [0, 1], not {getattr(self, name)}")

    def stability_ratio(self, n_cirri: int) -> float:
        """``n_cirri * spring_constant / eta``: the explicit step is stable below 2.

        With all ``n`` cirri attached and stretched alike, one step shrinks their common stretch by
        the factor ``1 - n k / eta``; at 2 or more it overshoots (the stretch grows and changes sign
        every step) and the cell flies off. (Rotation is safer: ``eta_rot = eta D^2 / 2`` gives a
        ratio at most half this one.)
        """
        return n_cirri * self.spring_constant / self.eta

    def instability(self, n_cirri: int) -> str | None:
        """Why this parameter set is numerically unstable for ``n_cirri`` cirri, or ``None``; the
        message names the stable range, ``eta > N·k/2``."""
        ratio = self.stability_ratio(n_cirri)
        if ratio < 2.0:
            return None
        return (f"N·k/eta = {n_cirri}·{self.spring_constant:g}/{self.eta:g} = {ratio:.3g} >= 2: the explicit "
                "step overshoots once many cirri are attached and the cell flies off; the stable range is "
                f"eta > N·k/2 = {n_cirri * self.spring_constant / 2:g} (or a lower --spring-constant)")

    def check_model(self, geometry, allow_unstable: bool = False) -> str | None:
        """Refuse a model the explicit scheme cannot compute with this layout: arithmetic that
        overflows (a friction or span so large that ``eta_rot`` is not finite) always, an unstable
        parameter set (:meth:`instability`) unless ``allow_unstable``; returns the instability
        allowed, if any, for a warning."""
        span = geometry.span
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            finite = bool(np.isfinite(self.kernel_vector(span)).all())
            # the largest first step: every cirrus pushing and pulling at once, over the frictions
            force = geometry.n_cirri * (self.cirrus_force + self.spring_constant * (span + self.detachment_length))
            step = np.array([force / self.eta, force * span / self.eta_rot(span)])
        if not finite:
            raise WalkerInputError(f"eta = {self.eta:g} with a layout of span {span:g} gives a rotational "
                                   "friction eta·D²/2 that is not a finite number")
        if not (np.isfinite(step).all() and step.max() <= MAX_STEP):
            raise WalkerInputError(f"eta = {self.eta:g} is too small for forces of this size: one step would move "
                                   f"the cell up to {step.max():g} (more than {MAX_STEP:g}), beyond finite arithmetic")
        why = self.instability(geometry.n_cirri)
        if why and not allow_unstable:
            raise WalkerInputError(f"unstable parameters: {why}; pass --allow-unstable to run it anyway")
        return why

    def eta_rot(self, span: float) -> float:
        """Rotational friction ``0.5 * eta * D**2`` for a layout of span ``D``."""
        return 0.5 * self.eta * span**2

    def kernel_vector(self, span: float) -> np.ndarray:
        """The float64 vector the physics kernels read (indices ``PRM_*``)."""
        v = np.empty(N_PRM)
        v[PRM_ETA] = self.eta
        v[PRM_ETA_ROT] = self.eta_rot(span)
        v[PRM_SPRING] = self.spring_constant
        v[PRM_FORCE] = self.cirrus_force
        v[PRM_DETACH] = self.detachment_length
        v[PRM_RULE_ALL] = 1.0 if self.detachment == "all" else 0.0
        v[PRM_P_SWITCH] = self.p_switch
        v[PRM_P10] = self.p10
        v[PRM_P01] = self.p01
        return v

    def to_dict(self) -> dict:
        return asdict(self)
