"""The shared pendulum as a PettingZoo ``ParallelEnv``; see ``pal_zoo.shared_pendulum_v0``."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from pal_zoo.dynamics import PendulumDynamics, sample_initial_state, wrap_angle
from pal_zoo.rendering import draw_frame
from pal_zoo.rewards import AngleReward, make_reward

# The reward terms reported in infos, as flat keys ``reward_<term>`` so that the
# same keys appear at reset and step (TorchRL builds its info spec from reset).
REWARD_TERMS = ("angle", "speed", "control")


def _per_agent(value: float | Sequence[float], n_agents: int, key: str) -> tuple[float, ...]:
    values = [value] * n_agents if np.isscalar(value) else list(value)
    if len(values) != n_agents:
        raise ValueError(f"{key} needs one value per agent ({n_agents}), got {len(values)}")
    for v in values:
        if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{key} must be positive finite numbers, got {value!r}")
    return tuple(float(v) for v in values)


class SharedPendulumEnv(ParallelEnv):
    """N agents apply controls to one pendulum; see the ``shared_pendulum_v0`` docstring."""

    metadata = {
        "name": "shared_pendulum_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        n_agents: int = 2,
        dynamics: str = "paper",
        control_limit: float | Sequence[float] = 5.0,
        total_control_limit: float = 10.0,
        rewards: Sequence[str | AngleReward | dict] | str | None = None,
        dt: float = 0.05,
        max_cycles: int | None = None,
        observe_partner_action: bool = False,
        render_mode: str | None = None,
        g: float = 10.0,
        m: float = 1.0,
        l: float = 1.0,
        max_speed: float = 8.0,
        reset_phi_range: tuple[float, float] = (-math.pi, math.pi),
        reset_omega_range: tuple[float, float] = (-8.0, 8.0),
    ):
        if not isinstance(n_agents, (int, np.integer)) or n_agents < 1:
            raise ValueError(f"n_agents must be an integer >= 1, got {n_agents!r}")
        if max_cycles is not None and (
            not isinstance(max_cycles, (int, np.integer)) or max_cycles < 1
        ):
            raise ValueError(f"max_cycles must be None or an integer >= 1, got {max_cycles!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.dynamics = PendulumDynamics(
            preset=dynamics,
            dt=dt,
            g=g,
            m=m,
            l=l,
            max_speed=max_speed,
            total_control_limit=total_control_limit,
        )
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.agents: list[str] = []
        self.control_limits = _per_agent(control_limit, n_agents, "control_limit")
        if rewards is None:
            rewards = ["cooperative"] * n_agents
        elif isinstance(rewards, (str, AngleReward)) or hasattr(rewards, "keys"):
            # One spec (name, instance or {"name": ..., **weights}) for every agent.
            rewards = [rewards] * n_agents
        if len(rewards) != n_agents:
            raise ValueError(f"rewards needs one name per agent ({n_agents}), got {list(rewards)}")
        self.rewards = [make_reward(r) for r in rewards]
        self.max_cycles = max_cycles
        self.observe_partner_action = bool(observe_partner_action)
        self.render_mode = render_mode
        self.reset_phi_range = tuple(reset_phi_range)
        self.reset_omega_range = tuple(reset_omega_range)
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._limits = np.asarray(self.control_limits, dtype=np.float64)
        self._observation_spaces = {
            a: self._make_observation_space(a) for a in self.possible_agents
        }
        self._action_spaces = {
            a: spaces.Box(-lim, lim, shape=(1,), dtype=np.float32)
            for a, lim in zip(self.possible_agents, self.control_limits)
        }
        omega_bound = max_speed if dynamics == "gym" else np.inf
        self.state_space = spaces.Box(
            np.array([-np.pi, -omega_bound], dtype=np.float32),
            np.array([np.pi, omega_bound], dtype=np.float32),
            dtype=np.float32,
        )
        self._rng = np.random.default_rng()
        self._x = np.zeros(2)
        self._last_controls = np.zeros(n_agents)
        self._cycles = 0

    # ----- spaces -------------------------------------------------------------------------
    def _make_observation_space(self, agent: str) -> spaces.Box:
        omega_bound = self.dynamics.max_speed if self.dynamics.preset == "gym" else np.inf
        low, high = [-np.pi, -omega_bound], [np.pi, omega_bound]
        if self.observe_partner_action:
            for j, lim in enumerate(self.control_limits):
                if j != self._index[agent]:
                    low.append(-lim)
                    high.append(lim)
        return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    # ----- core API -----------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start a run. ``options={"state": (phi, omega)}`` sets the initial state."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        options = options or {}
        if "state" in options:
            x = np.asarray(options["state"], dtype=np.float64)
            if x.shape != (2,) or not np.all(np.isfinite(x)):
                raise ValueError(
                    f"options['state'] must be finite (phi, omega), got {options['state']!r}"
                )
            self._x = x.copy()
        else:
            self._x = sample_initial_state(self._rng, self.reset_phi_range, self.reset_omega_range)
        self.agents = list(self.possible_agents)
        self._last_controls = np.zeros(len(self.possible_agents))
        self._cycles = 0
        observations = {a: self._observe(a) for a in self.agents}
        zero_terms = {f"reward_{k}": 0.0 for k in REWARD_TERMS}
        infos = {
            a: {"applied_controls": self._last_controls.copy(), **zero_terms} for a in self.agents
        }
        return observations, infos

    def step(self, actions: dict[str, Any]):
        """Apply every live agent's action (clipped to its limit) and advance one ``dt``."""
        if not self.agents:
            raise ValueError("step() called on a finished run; call reset() first")
        controls = self._validate(actions)
        phi, omega = self._x
        rewards, infos = {}, {}
        for a in self.agents:
            i = self._index[a]
            terms = self.rewards[i].terms(phi, omega, controls[i])
            rewards[a] = float(terms.pop("reward"))
            infos[a] = {
                "applied_controls": controls.copy(),
                **{f"reward_{k}": float(terms[k]) for k in REWARD_TERMS},
            }
        self._x = self.dynamics.step(self._x, controls)
        self._last_controls = controls
        self._cycles += 1
        truncated = self.max_cycles is not None and self._cycles >= self.max_cycles
        observations = {a: self._observe(a) for a in self.agents}
        terminations = {a: False for a in self.agents}
        truncations = {a: truncated for a in self.agents}
        if truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _validate(self, actions: dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ValueError(
                f"actions must be a dict of agent -> action, got {type(actions).__name__}"
            )
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"unknown agent(s) {unknown} in actions; agents are {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"missing action(s) for agent(s) {missing}")
        controls = np.zeros(len(self.possible_agents))
        for a in self.agents:
            try:
                value = np.asarray(actions[a], dtype=np.float64)
            except (TypeError, ValueError) as err:
                raise ValueError(f"action of {a} is not numeric: {actions[a]!r}") from err
            if value.shape not in ((), (1,)):
                raise ValueError(f"action of {a} must have shape (1,), got shape {value.shape}")
            u = float(value.reshape(()))
            if not math.isfinite(u):
                raise ValueError(f"action of {a} is not finite: {u}")
            i = self._index[a]
            controls[i] = min(max(u, -self._limits[i]), self._limits[i])
        return controls

    def _observe(self, agent: str) -> np.ndarray:
        obs = [wrap_angle(self._x[0]), self._x[1]]
        if self.observe_partner_action:
            i = self._index[agent]
            obs.extend(np.delete(self._last_controls, i))
        return np.asarray(obs, dtype=np.float32)

    def state(self) -> np.ndarray:
        """The global state (phi wrapped, omega), float32."""
        return np.array([wrap_angle(self._x[0]), self._x[1]], dtype=np.float32)

    @property
    def physical_state(self) -> np.ndarray:
        """The unwrapped float64 state the dynamics integrate (a copy)."""
        return self._x.copy()

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        return draw_frame(self._x[0], self._last_controls, self.control_limits)

    def close(self) -> None:
        pass
