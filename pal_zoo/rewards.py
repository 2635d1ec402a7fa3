"""Per-agent rewards by name, computed on the wrapped angle.

Every reward is ``r_i(phi_n, omega, u_i)``: it sees the state and the agent's own
applied control only (the paper's rewards do not depend on the partners'
controls). Like the dynamics, rewards are written once over array operators and
work on NumPy arrays, torch tensors and floats alike.

Registry (``REWARDS``):

``cooperative``
    ``-phi^2 - 0.1 omega^2 - 0.01 u^2``: swing up and hold upright (paper).
``diff_goal_symmetric``
    ``-(|phi| - pi/4)^2 - 0.1 omega^2 - 0.1 u^2``: agent 1 of the different-goals
    setup, with two optima at +-phi_opt.
``diff_goal_positive``
    ``-(phi - pi/4)^2 - 0.1 omega^2 - 0.1 u^2``: agent 2 of the different-goals
    setup, one optimum at +phi_opt.

Variants of the authors' public implementation are options of the same classes
(``control_weight=0.001`` for the cooperative case, ``negative_side_weight=0.7``
for agent 1), built with :func:`make_reward`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from pal_zoo.dynamics import wrap_angle


def _abs(x: Any) -> Any:
    return torch.abs(x) if isinstance(x, torch.Tensor) else np.abs(x)


@dataclass(frozen=True)
class AngleReward:
    """``-w_phi * (angle_error)^2 - w_omega * omega^2 - w_u * u^2`` with a named angle error.

    ``symmetric``: the error is ``|phi| - target`` (optima at +-target), else ``phi - target``.
    ``negative_side_weight`` scales the angle term where ``phi < 0`` (public-code variant).
    """

    name: str
    target: float = 0.0
    symmetric: bool = False
    angle_weight: float = 1.0
    speed_weight: float = 0.1
    control_weight: float = 0.01
    negative_side_weight: float = 1.0

    def terms(self, phi: Any, omega: Any, u_own: Any) -> dict[str, Any]:
        """The reward's terms (each already signed and weighted) and their sum ``reward``."""
        phi_n = wrap_angle(phi)
        err = (_abs(phi_n) if self.symmetric else phi_n) - self.target
        angle = -self.angle_weight * err**2
        if self.negative_side_weight != 1.0:
            # ``angle * mask`` first: a bool tensor times a float gives the default dtype
            # (float32), which would round the weight of a float64 reward.
            angle = angle + angle * (phi_n < 0) * (self.negative_side_weight - 1.0)
        speed = -self.speed_weight * omega**2
        control = -self.control_weight * u_own**2
        return {
            "angle": angle,
            "speed": speed,
            "control": control,
            "reward": angle + speed + control,
        }

    def __call__(self, phi: Any, omega: Any, u_own: Any) -> Any:
        return self.terms(phi, omega, u_own)["reward"]

    @property
    def preferred_angles(self) -> tuple[float, ...]:
        """Angles the angle term alone is best at (before control cost)."""
        return (-self.target, self.target) if self.symmetric and self.target else (self.target,)


REWARDS: dict[str, AngleReward] = {
    "cooperative": AngleReward("cooperative", control_weight=0.01),
    "diff_goal_symmetric": AngleReward(
        "diff_goal_symmetric", target=math.pi / 4, symmetric=True, control_weight=0.1
    ),
    "diff_goal_positive": AngleReward("diff_goal_positive", target=math.pi / 4, control_weight=0.1),
}

RewardFn = Callable[[Any, Any, Any], Any]


def make_reward(spec: str | AngleReward | dict, **overrides: Any) -> AngleReward:
    """Build a reward from a registry name, a mapping ``{"name": ..., **weights}`` or an instance."""
    if isinstance(spec, AngleReward):
        base = spec
    else:
        if isinstance(spec, dict) or hasattr(spec, "keys"):
            spec = dict(spec)
            overrides = {**{k: v for k, v in spec.items() if k != "name"}, **overrides}
            spec = spec.get("name")
        if spec not in REWARDS:
            raise ValueError(f"unknown reward {spec!r}; allowed: {sorted(REWARDS)}")
        base = REWARDS[spec]
    allowed = {
        "target",
        "symmetric",
        "angle_weight",
        "speed_weight",
        "control_weight",
        "negative_side_weight",
    }
    unknown = set(overrides) - allowed
    if unknown:
        raise ValueError(f"unknown reward option(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    return replace(base, **overrides) if overrides else base
