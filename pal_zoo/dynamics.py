"""Shared-pendulum dynamics: the one source of truth for reality and every internal simulation.

The step functions are written once over array operators and work unchanged on
NumPy arrays (the real environment, cheap for a single pendulum) and on torch
tensors of any batch shape (imagination rollouts, metrics, tests). Angles are
``phi = 0`` upright; ``omega`` is the angular velocity.

Two presets (see DESIGN section 2):

``paper``
    The equation printed in the paper, read literally: explicit Euler with unit
    control gain and no speed clip::

        phi'   = phi + omega * dt
        omega' = omega + (1.5 * g / l * sin(phi) + sum_i u_i) * dt

    Explicit Euler adds a little energy every step, so an uncontrolled pendulum
    swings ever higher and ends up spinning. This is the paper's system; we keep it.

``gym``
    The authors' public implementation, which wraps Gym's ``Pendulum``:
    semi-implicit Euler, control gain ``3 / (m l^2)``, the summed control clipped
    to ``total_control_limit`` and the speed clipped to ``max_speed``. With all
    partners at zero this equals gymnasium's ``Pendulum-v1`` step for step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch

DynamicsName = Literal["paper", "gym"]
DYNAMICS_PRESETS: tuple[str, ...] = ("paper", "gym")


def _ops(x: Any):
    """Return (sin, clip) for the array library ``x`` belongs to."""
    if isinstance(x, torch.Tensor):
        return torch.sin, torch.clamp
    return np.sin, np.clip


def wrap_angle(phi: Any) -> Any:
    """Wrap angles to (-pi, pi] (0 upright), for NumPy arrays, tensors or floats."""
    # The second ``%`` maps a remainder that rounded up to exactly 2 pi (inputs a hair
    # above pi + 2 k pi) back to 0, so such inputs give pi rather than -pi.
    return math.pi - ((math.pi - phi) % (2 * math.pi)) % (2 * math.pi)


@dataclass(frozen=True)
class PendulumDynamics:
    """Parameters of the shared pendulum and its one-step map ``f(x, u_1..u_N)``.

    ``step`` takes controls already clipped to each agent's own limit; the total
    limit and the speed clip of the ``gym`` preset are applied here.
    """

    preset: str = "paper"
    dt: float = 0.05
    g: float = 10.0
    m: float = 1.0
    l: float = 1.0
    max_speed: float = 8.0
    total_control_limit: float = 10.0

    def __post_init__(self) -> None:
        if self.preset not in DYNAMICS_PRESETS:
            raise ValueError(
                f"dynamics preset must be one of {DYNAMICS_PRESETS}, got {self.preset!r}"
            )
        for key in ("dt", "g", "m", "l", "max_speed", "total_control_limit"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"dynamics {key} must be a positive finite number, got {value!r}")

    @property
    def control_gain(self) -> float:
        """Angular acceleration per unit of control (1 for ``paper``, 3/(m l^2) for ``gym``)."""
        return 1.0 if self.preset == "paper" else 3.0 / (self.m * self.l**2)

    @property
    def gravity_gain(self) -> float:
        """Angular acceleration from gravity at the horizontal: 1.5 g / l."""
        return 1.5 * self.g / self.l

    def total_control(self, controls: Any) -> Any:
        """Sum the agents' controls along the last axis; the ``gym`` preset clips the sum."""
        total = controls.sum(-1)
        if self.preset == "gym":
            _, clip = _ops(total)
            total = clip(total, -self.total_control_limit, self.total_control_limit)
        return total

    def step(self, state: Any, controls: Any) -> Any:
        """One step ``x_{k+1} = f(x_k, u)``; ``state[..., 2]`` = (phi, omega), ``controls[..., N]``."""
        sin, clip = _ops(state)
        phi, omega = state[..., 0], state[..., 1]
        accel = self.gravity_gain * sin(phi) + self.control_gain * self.total_control(controls)
        if self.preset == "paper":
            new_phi = phi + omega * self.dt
            new_omega = omega + accel * self.dt
        else:
            new_omega = clip(omega + accel * self.dt, -self.max_speed, self.max_speed)
            new_phi = phi + new_omega * self.dt
        if isinstance(state, torch.Tensor):
            return torch.stack((new_phi, new_omega), dim=-1)
        return np.stack((new_phi, new_omega), axis=-1)

    def holding_control(self, phi: Any) -> Any:
        """Total control that holds the pendulum at rest at angle ``phi``."""
        sin, _ = _ops(phi)
        return -self.gravity_gain * sin(phi) / self.control_gain


def sample_initial_state(
    rng: np.random.Generator,
    phi_range: tuple[float, float] = (-math.pi, math.pi),
    omega_range: tuple[float, float] = (-8.0, 8.0),
    size: int | None = None,
) -> np.ndarray:
    """Draw ``(phi, omega)`` from the reset distribution, U(phi_range) x U(omega_range)."""
    shape = () if size is None else (size,)
    phi = rng.uniform(*phi_range, size=shape)
    omega = rng.uniform(*omega_range, size=shape)
    return np.stack((phi, omega), axis=-1)
