"""The value analysis of the different-goals setup (DESIGN section 4, paper section V.D).

``V_1(x) = max_u Q_1(x, u)`` of agent 1's critic at ``x = (+phi, 0)`` and
``(-phi, 0)``, for ``phi_opt`` (computed from the configured reward and dynamics,
never typed in) and for the angle the run actually settled at.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from experiments import metrics
from pal_zoo.dynamics import PendulumDynamics
from pal_zoo.rewards import AngleReward


def value_analysis(
    controller,
    dynamics: PendulumDynamics,
    partner_reward: AngleReward,
    phi: np.ndarray,
    dt: float,
    settle_s: float,
    n_grid: int,
) -> dict[str, Any]:
    """Agent 1's state values at +-phi_opt and +-the settled angle."""
    phi_opt = metrics.optimal_resting_angle(dynamics, partner_reward)
    settled = metrics.settled_angle(phi, dt, settle_s)
    angles = {"phi_opt": phi_opt, "settled": settled}
    out: dict[str, Any] = {
        "phi_opt": phi_opt,
        "phi_opt_definition": (
            f"the resting angle maximising the per-step reward '{partner_reward.name}' of the "
            "partner when the partner alone supplies the holding control, under the "
            f"'{dynamics.preset}' dynamics"
        ),
        "settled_angle": settled,
        "settled_angle_definition": f"median |phi| over the last {settle_s:g} s of the run",
        "settled_side": "+" if float(np.median(phi[-max(1, round(settle_s / dt)) :])) >= 0 else "-",
    }
    for name, angle in angles.items():
        states = torch.tensor([[-angle, 0.0], [angle, 0.0]])
        v_minus, v_plus = controller.state_value(states, n_grid).tolist()
        out[f"V1_minus_{name}"] = v_minus
        out[f"V1_plus_{name}"] = v_plus
        out[f"V1_plus_minus_minus_{name}"] = v_plus - v_minus
    return out
