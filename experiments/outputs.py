"""What a run writes into its directory: per-second rows, summary, figure, GIF, value analysis."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from experiments import metrics  # noqa: E402
from experiments.reality import Trajectory  # noqa: E402
from pal_zoo.rendering import draw_frame, write_gif  # noqa: E402

WALL_CLOCK_COLUMNS = ("wall_s", "rtf")


class MetricsCSV:
    """``metrics.csv``: one row per logging interval, written as the run goes."""

    def __init__(self, path: Path, columns: list[str]):
        self.columns = columns
        self._file = open(path, "w", newline="")  # noqa: SIM115 - closed in close()
        self._writer = csv.DictWriter(self._file, fieldnames=columns)
        self._writer.writeheader()

    def write(self, row: dict[str, float]) -> None:
        self._writer.writerow({k: row.get(k, math.nan) for k in self.columns})
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def interval_row(
    traj_phi: np.ndarray,
    controls: np.ndarray,
    rewards: np.ndarray,
    omega: np.ndarray,
    agents: list[str],
    k0: int,
    k1: int,
    dt: float,
    target: float,
    tolerance: float,
) -> dict[str, float]:
    """The per-interval reality columns for steps ``[k0, k1)``."""
    row: dict[str, float] = {
        "time_s": k1 * dt,
        "phi": float(traj_phi[k1]),
        "omega": float(omega[k1]),
    }
    rewards_per_s = metrics.reward_summary(rewards[k0:k1], dt)
    for i, a in enumerate(agents):
        row[f"u_{a}"] = float(controls[k0:k1, i].mean())
        row[f"reward_{a}"] = rewards_per_s["per_agent"][i]
    row["reward_mean"] = rewards_per_s["mean"]
    row["reward_team"] = rewards_per_s["team"]
    row["upright"] = metrics.upright_fraction(traj_phi[k0 + 1 : k1 + 1], target, tolerance)
    return row


def plot_run(
    traj: Trajectory,
    path: Path,
    title: str,
    limits: list[float],
    target: float = 0.0,
    tolerance: float = 0.2,
) -> Path:
    """A figure like the paper's: the angle and each agent's control over real time."""
    t = traj.time_s
    fig, (ax_phi, ax_u) = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    ax_phi.plot(t, traj.phi, lw=0.7, color="k")
    ax_phi.axhspan(
        target - tolerance,
        target + tolerance,
        color="tab:green",
        alpha=0.15,
        label=f"target ± {tolerance} rad",
    )
    ax_phi.set_ylabel("φ [rad]")
    ax_phi.set_ylim(-math.pi - 0.1, math.pi + 0.1)
    ax_phi.legend(loc="upper right", fontsize=8)
    for i, a in enumerate(traj.agents):
        ax_u.plot(t[:-1], traj.controls[:, i], lw=0.6, label=a, alpha=0.8)
    lim = max(limits)
    ax_u.set_ylim(-1.1 * lim, 1.1 * lim)
    ax_u.set_ylabel("u [rad/s²]")
    ax_u.set_xlabel("real time [s]")
    ax_u.legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_rollout_gif(
    traj: Trajectory, path: Path, last_s: float, limits: list[float], fps: int = 10
) -> Path | None:
    """The last ``last_s`` seconds of reality as a GIF (every ``1 / (fps dt)``-th step)."""
    if last_s <= 0 or traj.n_steps == 0:
        return None
    stride = max(1, round(1.0 / (fps * traj.dt)))
    k0 = max(0, traj.n_steps - round(last_s / traj.dt))
    frames = [
        draw_frame(traj.phi[k], traj.controls[min(k, traj.n_steps - 1)], limits, size=160)
        for k in range(k0, traj.n_steps + 1, stride)
    ]
    return write_gif(frames, path, fps=fps)


def run_summary(
    traj: Trajectory,
    wall_s: float,
    seed: int,
    setup: str,
    target: float,
    tolerance: float,
    hold_s: float,
    early_s: float,
) -> dict[str, Any]:
    duration = traj.n_steps * traj.dt
    swing = metrics.first_swing_up_time(traj.phi, traj.dt, target, tolerance, hold_s)
    return {
        "setup": setup,
        "seed": seed,
        "duration_s": duration,
        "first_swing_up_time_s": swing,
        f"reward_per_s_first_{early_s:g}s": metrics.reward_summary(
            traj.rewards, traj.dt, 0.0, early_s
        ),
        "reward_per_s_whole_run": metrics.reward_summary(traj.rewards, traj.dt),
        "upright_fraction": metrics.upright_fraction(traj.phi, target, tolerance),
        "wall_s": wall_s,
        "real_time_factor": metrics.real_time_factor(duration, wall_s),
    }


def write_json(path: Path, data: dict) -> Path:
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return clean(v.item())
        return v

    path.write_text(json.dumps(clean(data), indent=2) + "\n")
    return path
