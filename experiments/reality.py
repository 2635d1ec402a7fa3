"""The reality loop: one continuing run of the shared pendulum, reset once at the start.

It steps the PettingZoo ``ParallelEnv`` directly rather than through TorchRL's
``PettingZooWrapper``: the controllers want one agent's numpy observation at a
time, the wrapper costs about 0.5 ms a step against 0.01 ms for the raw env
(STACK-NOTES), and the wrapper's grouped tensordicts would have to be split
again per agent. The wrapper is tested against the env (``check_env_specs``)
for users who want TorchRL collectors on reality.

Each controller gets its own observation and reward, and, after the step, the
sum of its partners' applied controls. Nothing else crosses between agents.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agents.controllers import Controller, RealStep
from pal_zoo.dynamics import wrap_angle
from pal_zoo.envs.shared_pendulum import SharedPendulumEnv


@dataclass
class Trajectory:
    """A real run: states at ``k * dt`` (``n_steps + 1`` of them), controls and rewards per step."""

    dt: float
    agents: list[str]
    phi: np.ndarray  # [T + 1], wrapped
    omega: np.ndarray  # [T + 1]
    controls: np.ndarray  # [T, N] applied
    rewards: np.ndarray  # [T, N]

    @property
    def n_steps(self) -> int:
        return len(self.controls)

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(len(self.phi)) * self.dt

    def save(self, path) -> None:
        np.savez(
            path,
            dt=self.dt,
            agents=np.array(self.agents),
            time_s=self.time_s,
            phi=self.phi,
            omega=self.omega,
            controls=self.controls,
            rewards=self.rewards,
        )


class RealityLoop:
    """Steps reality and records it; the arrays fill up as the run goes on."""

    def __init__(self, env: SharedPendulumEnv, controllers: dict[str, Controller], n_steps: int):
        self.env = env
        self.controllers = controllers
        self.agents = list(env.possible_agents)
        self.n_steps = int(n_steps)
        n = len(self.agents)
        self.phi = np.empty(self.n_steps + 1)
        self.omega = np.empty(self.n_steps + 1)
        self.controls = np.empty((self.n_steps, n))
        self.rewards = np.empty((self.n_steps, n))
        self.steps_done = 0

    def run(
        self,
        seed: int,
        on_interval: Callable[[RealityLoop, float], None] | None = None,
        interval_steps: int = 20,
    ) -> float:
        """Reset once with ``seed`` and run every step; ``on_interval(loop, wall_s)`` every
        ``interval_steps``. Returns the wall-clock seconds of the whole loop, learning included."""
        env, controllers, agents = self.env, self.controllers, self.agents
        obs, _ = env.reset(seed=seed)
        x = env.physical_state
        self.phi[0], self.omega[0] = wrap_angle(x[0]), x[1]
        dt = env.dynamics.dt
        start = time.perf_counter()
        for k in range(self.n_steps):
            actions = {a: np.array([controllers[a].act(obs[a])], dtype=np.float32) for a in agents}
            next_obs, rew, _, _, infos = env.step(actions)
            applied = infos[agents[0]]["applied_controls"]
            total = float(applied.sum())
            for i, a in enumerate(agents):
                controllers[a].observe(
                    RealStep(
                        observation=obs[a],
                        action=float(applied[i]),
                        partner_action=total - float(applied[i]),
                        reward=float(rew[a]),
                        next_observation=next_obs[a],
                        time_s=(k + 1) * dt,
                    )
                )
                self.rewards[k, i] = rew[a]
            self.controls[k] = applied
            x = env.physical_state
            self.phi[k + 1], self.omega[k + 1] = wrap_angle(x[0]), x[1]
            obs = next_obs
            self.steps_done = k + 1
            if on_interval is not None and (k + 1) % interval_steps == 0:
                on_interval(self, time.perf_counter() - start)
        return time.perf_counter() - start

    def trajectory(self) -> Trajectory:
        k = self.steps_done
        return Trajectory(
            self.env.dynamics.dt,
            self.agents,
            self.phi[: k + 1].copy(),
            self.omega[: k + 1].copy(),
            self.controls[:k].copy(),
            self.rewards[:k].copy(),
        )
