"""The metrics of DESIGN section 4, defined once and used by runs, reports, benchmarks and tests.

All functions take plain arrays of a real trajectory: ``phi[k]`` and
``omega[k]`` are the state at real time ``k * dt`` (before step ``k``), and
``rewards[k, i]`` is agent ``i``'s reward of step ``k``.
"""

from __future__ import annotations

import math

import numpy as np

from pal_zoo.dynamics import PendulumDynamics, wrap_angle
from pal_zoo.rewards import AngleReward


def _window(n_steps: int, dt: float, start_s: float, end_s: float | None) -> slice:
    start = max(0, round(start_s / dt))
    end = n_steps if end_s is None else min(n_steps, round(end_s / dt))
    return slice(start, max(start, end))


def reward_per_second(
    rewards: np.ndarray, dt: float, start_s: float = 0.0, end_s: float | None = None
) -> np.ndarray:
    """Each agent's rewards summed over ``[start_s, end_s)``, divided by the window in seconds."""
    rewards = np.asarray(rewards, dtype=np.float64)
    if rewards.ndim == 1:
        rewards = rewards[:, None]
    window = _window(len(rewards), dt, start_s, end_s)
    n = window.stop - window.start
    if n == 0:
        return np.full(rewards.shape[1], np.nan)
    return rewards[window].sum(axis=0) / (n * dt)


def reward_summary(
    rewards: np.ndarray, dt: float, start_s: float = 0.0, end_s: float | None = None
) -> dict[str, float | list[float]]:
    """Reward per second per agent, their mean (the headline figure) and the team sum."""
    per_agent = reward_per_second(rewards, dt, start_s, end_s)
    return {
        "per_agent": [float(v) for v in per_agent],
        "mean": float(np.mean(per_agent)),
        "team": float(np.sum(per_agent)),
    }


def within(phi: np.ndarray, target: float = 0.0, tolerance: float = 0.2) -> np.ndarray:
    """Whether each angle is within ``tolerance`` of ``target`` (compared wrapped)."""
    return np.abs(wrap_angle(np.asarray(phi, dtype=np.float64) - target)) <= tolerance


def first_swing_up_time(
    phi: np.ndarray, dt: float, target: float = 0.0, tolerance: float = 0.2, hold_s: float = 1.0
) -> float | None:
    """The first real time t at which the pendulum stays near ``target`` from t to t + hold_s.

    ``None`` if it never does. The hold covers the samples at t, t + dt, ..., t + hold_s.
    """
    ok = within(phi, target, tolerance)
    need = round(hold_s / dt) + 1
    run = 0
    for k, flag in enumerate(ok):
        run = run + 1 if flag else 0
        if run >= need:
            return float((k - need + 1) * dt)
    return None


def upright_fraction(phi: np.ndarray, target: float = 0.0, tolerance: float = 0.2) -> float:
    """Share of real time spent within ``tolerance`` of ``target``."""
    ok = within(phi, target, tolerance)
    return float(ok.mean()) if len(ok) else float("nan")


def real_time_factor(simulated_s: float, wall_s: float) -> float:
    """Simulated real seconds per wall-clock second; above 1 keeps up with a real pendulum."""
    return simulated_s / wall_s if wall_s > 0 else float("inf")


def settled_angle(phi: np.ndarray, dt: float, last_s: float = 60.0) -> float:
    """Median |phi| over the last ``last_s`` seconds: where the run actually settles."""
    n = max(1, round(last_s / dt))
    return float(np.median(np.abs(wrap_angle(np.asarray(phi[-n:], dtype=np.float64)))))


def optimal_resting_angle(
    dynamics: PendulumDynamics, reward: AngleReward, n_grid: int = 200001
) -> float:
    """The resting angle maximising ``reward`` when its agent alone supplies the holding control.

    At rest (omega = 0) at angle phi the holding control is
    ``-1.5 g / l * sin(phi) / gain``; this searches phi in [-pi/2, pi/2] on a
    dense grid. For the different-goals setup pass agent 2's reward: this is
    the paper's phi_opt, computed from the configured reward and dynamics.
    """
    phi = np.linspace(-math.pi / 2, math.pi / 2, int(n_grid))
    u = dynamics.holding_control(phi)
    values = reward(phi, np.zeros_like(phi), u)
    return float(phi[int(np.argmax(values))])
