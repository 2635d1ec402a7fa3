"""Scripted partners: fixed, switching and blending control laws of the state and real time.

The authors tested identification against such partners. Each law maps
``(t, phi, omega)`` to a control, clipped to the partner's limit.

Laws: ``zero``; ``constant``; ``tanh_feedback`` (a fixed nonlinear law,
``-limit * tanh(gain_phi * sin(phi) + gain_omega * omega)``); ``energy_pd``
(energy pumping to swing up, PD control near the top; uses the known
dynamics); ``switching`` (law ``first`` until ``switch_time_s``, then
``second``); ``blending`` (a weight moving smoothly between ``first`` and
``second`` with period ``blend_period_s``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from agents.params import require
from pal_zoo.dynamics import PendulumDynamics, wrap_angle

Law = Callable[[float, float, float], float]
BASE_LAWS = ("zero", "constant", "tanh_feedback", "energy_pd")
LAWS = BASE_LAWS + ("switching", "blending")


@dataclass
class ScriptedParams:
    """A scripted partner's law and its parameters."""

    law: str = "tanh_feedback"  # zero | constant | tanh_feedback | energy_pd | switching | blending
    constant: float = 0.0  # control of the constant law
    gain_phi: float = 2.0  # tanh_feedback: gain on sin(phi)
    gain_omega: float = 0.5  # tanh_feedback: gain on omega
    pd_kp: float = 40.0  # energy_pd: proportional gain near the top
    pd_kd: float = 8.0  # energy_pd: derivative gain near the top
    pd_zone: float = 0.4  # energy_pd: |phi| below which PD takes over (rad)
    first: str = "tanh_feedback"  # switching / blending: the law before / at weight 0
    second: str = "energy_pd"  # switching / blending: the law after / at weight 1
    second_gain_phi: float = -2.0  # the second law's gain_phi when it is tanh_feedback
    switch_time_s: float = 30.0  # switching: real time of the switch
    blend_period_s: float = 60.0  # blending: period of the weight's cycle

    def validate(self, prefix: str = "scripted") -> None:
        require(self.law in LAWS, f"{prefix}.law", f"one of {LAWS}", self.law)
        for key in ("first", "second"):
            value = getattr(self, key)
            require(value in BASE_LAWS, f"{prefix}.{key}", f"one of {BASE_LAWS}", value)
        require(self.switch_time_s >= 0, f"{prefix}.switch_time_s", ">= 0", self.switch_time_s)
        require(self.blend_period_s > 0, f"{prefix}.blend_period_s", "> 0", self.blend_period_s)


def _base_law(
    name: str,
    p: ScriptedParams,
    limit: float,
    dynamics: PendulumDynamics,
    gain_phi: float | None = None,
) -> Law:
    if name == "zero":
        return lambda t, phi, omega: 0.0
    if name == "constant":
        return lambda t, phi, omega: p.constant
    if name == "tanh_feedback":
        k_phi = p.gain_phi if gain_phi is None else gain_phi
        return lambda t, phi, omega: (
            -limit * math.tanh(k_phi * math.sin(phi) + p.gain_omega * omega)
        )
    if name == "energy_pd":
        g, gain = dynamics.gravity_gain, dynamics.control_gain

        def energy_pd(t: float, phi: float, omega: float) -> float:
            phi = wrap_angle(phi)
            if abs(phi) < p.pd_zone:
                return -(p.pd_kp * phi + p.pd_kd * omega) / gain
            # E = omega^2 / 2 + g cos(phi); upright rest has E = g; dE/dt = gain * u * omega.
            deficit = g - (0.5 * omega**2 + g * math.cos(phi))
            return limit * math.tanh(2.0 * deficit * omega)

        return energy_pd
    raise ValueError(f"unknown law {name!r}; allowed: {BASE_LAWS}")


def make_law(params: ScriptedParams, limit: float, dynamics: PendulumDynamics) -> Law:
    """The law as a function ``(t, phi, omega) -> u``, clipped to ``[-limit, limit]``."""
    params.validate()
    if params.law in BASE_LAWS:
        inner = _base_law(params.law, params, limit, dynamics)
    else:
        first = _base_law(params.first, params, limit, dynamics)
        second = _base_law(params.second, params, limit, dynamics, gain_phi=params.second_gain_phi)
        if params.law == "switching":

            def inner(t, phi, omega):
                return (first if t < params.switch_time_s else second)(t, phi, omega)
        else:

            def inner(t, phi, omega):
                w = 0.5 - 0.5 * math.cos(2 * math.pi * t / params.blend_period_s)
                return (1 - w) * first(t, phi, omega) + w * second(t, phi, omega)

    def law(t: float, phi: float, omega: float) -> float:
        return min(max(float(inner(t, phi, omega)), -limit), limit)

    return law
