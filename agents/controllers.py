"""Controllers: what acts for one agent in reality, and how it learns.

A controller sees only its own agent's observation and reward stream, plus
the partners' applied controls after each step (:class:`RealStep`). It is
built from its own parameters alone and holds no reference to any other
controller or to the real environment.

- :class:`PALController`: DDPG-PAL. Identification on real data, DDPG in the
  internal simulation, the actor applied deterministically in reality. With
  ``partner.enabled=False`` it is the paper's *oblivious* agent.
- :class:`BaselineController`: an independent DDPG learner acting (with
  exploration noise) and learning in reality.
- :class:`ScriptedController`: a fixed, switching or blending control law.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict

from agents.ddpg import DDPGLearner, DDPGParams
from agents.imagination import ImaginationParams, ImaginedPendulumEnv
from agents.params import require
from agents.partner import PartnerIdentifier, PartnerParams
from agents.scripted import ScriptedParams, make_law
from pal_zoo.dynamics import PendulumDynamics
from pal_zoo.rewards import AngleReward

TRANSITION_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)


@dataclass(frozen=True)
class RealStep:
    """One real step as one agent sees it."""

    observation: np.ndarray  # own observation before the step
    action: float  # own applied (clipped) control
    partner_action: float  # the partners' applied controls, summed
    reward: float  # own reward
    next_observation: np.ndarray  # own observation after the step
    time_s: float  # real time after the step


class Controller(abc.ABC):
    """The interface the reality loop uses."""

    kind: str = "controller"
    metric_names: tuple[str, ...] = ()  # the keys log_metrics() reports

    @abc.abstractmethod
    def act(self, observation: np.ndarray) -> float:
        """The control to apply now."""

    @abc.abstractmethod
    def observe(self, step: RealStep) -> None:
        """Take in one real step (and learn, on the controller's own schedule)."""

    def log_metrics(self) -> dict[str, float]:
        """Scalars accumulated since the last call (losses, partner error)."""
        return {}

    @abc.abstractmethod
    def state_dict(self) -> dict:
        """Everything needed to continue (weights, optimisers, counters)."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`."""


class _LossMeter:
    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def add(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + float(v)
            self.counts[k] = self.counts.get(k, 0) + 1

    def pop(self) -> dict[str, float]:
        out = {k: self.sums[k] / self.counts[k] for k in self.sums}
        self.sums, self.counts = {}, {}
        return out


def real_steps(seconds: float, dt: float, key: str = "seconds") -> int:
    """Whole real steps in ``seconds``; a ValueError naming ``key`` unless a positive multiple of dt."""
    steps = round(seconds / dt)
    if steps < 1 or not math.isclose(steps * dt, seconds, rel_tol=1e-6, abs_tol=1e-9):
        raise ValueError(f"{key} must be a positive multiple of dt={dt}, got {seconds}")
    return steps


class PALController(Controller):
    """A DDPG-PAL (or, with identification disabled, an oblivious DDPG agent)."""

    def __init__(
        self,
        dt: float,
        dynamics: PendulumDynamics,
        reward: AngleReward,
        action_limit: float,
        partner_limit: float,
        ddpg: DDPGParams,
        partner: PartnerParams,
        imagination: ImaginationParams,
        reset_phi_range: tuple[float, float] = (-math.pi, math.pi),
        reset_omega_range: tuple[float, float] = (-8.0, 8.0),
        seed: int | None = None,
    ):
        imagination.validate()
        self.kind = "pal" if partner.enabled else "oblivious"
        self.metric_names = ("loss_actor", "loss_value", "partner_error", "updates")
        self.dt = float(dt)
        self.reward = reward
        self.action_limit = float(action_limit)
        self.imagination = imagination
        self.identifier = PartnerIdentifier(2, dt, partner)
        self.learner = DDPGLearner(2, action_limit, ddpg, buffer_size=imagination.buffer_size())
        self.imagined_env = ImaginedPendulumEnv(
            dynamics,
            reward,
            self.identifier.model,
            action_limit,
            partner_limit,
            batch_size=imagination.n_envs,
            episode_steps=imagination.episode_steps,
            reset_phi_range=reset_phi_range,
            reset_omega_range=reset_omega_range,
            reality_start_fraction=imagination.reality_start_fraction,
            seed=seed,
        )
        self.round_interval = real_steps(
            imagination.round_interval_s, dt, "imagination.round_interval_s"
        )
        self._td = None
        self._real_steps = 0
        self._update_credit = 0.0
        self._meter = _LossMeter()
        self.imagined_steps = 0

    def act(self, observation: np.ndarray) -> float:
        state = torch.as_tensor(observation[:2], dtype=torch.float32)
        return float(self.learner.act(state))

    def observe(self, step: RealStep) -> None:
        self.identifier.add(torch.as_tensor(step.observation[:2]), step.partner_action)
        self._real_steps += 1
        if self._real_steps % self.round_interval == 0:
            self.imagine_and_learn()

    @torch.no_grad()
    def imagine_step(self) -> None:
        """One step of every imagined pendulum under the exploring policy, into the RL buffer."""
        if self._td is None:
            self._td = self.imagined_env.reset()
        self._td = self.learner.policy(self._td)
        data, self._td = self.imagined_env.step_and_maybe_reset(self._td)
        self.learner.store(data.select(*TRANSITION_KEYS))
        self.imagined_steps += self.imagined_env.batch_size.numel()

    def imagine_and_learn(self) -> None:
        """One round of the internal simulation: imagined steps with updates between them."""
        p = self.imagination
        if p.reality_start_fraction > 0:
            recent = self.identifier.recent(self.identifier.capacity)
            self.imagined_env.set_reality_states(None if recent is None else recent["observation"])
        per_step = p.updates_per_round / p.steps_per_round
        for _ in range(p.steps_per_round):
            self.imagine_step()
            self._update_credit += per_step
            n = int(self._update_credit)
            if n and self.learner.ready:
                self._update_credit -= n
                self._meter.add(self.learner.train(n))
            elif not self.learner.ready:
                self._update_credit = 0.0

    def state_value(self, states: torch.Tensor, n_grid: int = 201) -> torch.Tensor:
        """``V(x) = max_u Q(x, u)`` over a dense grid of the agent's own controls."""
        return _state_value(self.learner, states, self.action_limit, n_grid)

    def log_metrics(self) -> dict[str, float]:
        out = self._meter.pop()
        out["partner_error"] = self.identifier.recent_error()
        out["updates"] = float(self.learner.n_updates)
        return out

    def state_dict(self) -> dict:
        return {"learner": self.learner.state_dict(), "identifier": self.identifier.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.learner.load_state_dict(state["learner"])
        self.identifier.load_state_dict(state["identifier"])


def _state_value(
    learner: DDPGLearner, states: torch.Tensor, limit: float, n_grid: int
) -> torch.Tensor:
    grid = torch.linspace(-limit, limit, int(n_grid))
    obs = states.float().unsqueeze(1).expand(-1, len(grid), -1)
    act = grid.view(1, -1, 1).expand(len(states), -1, 1)
    return learner.q_value(obs, act).squeeze(-1).max(dim=1).values


@dataclass
class BaselineParams:
    """The independent learner's schedule in reality."""

    update_interval_s: float = 0.1  # real seconds between learning rounds
    updates_per_round: int = 1  # DDPG updates per round
    buffer_span_s: float = 10.0  # the replay buffer holds the last span of reality

    def validate(self, prefix: str = "baseline") -> None:
        require(
            self.update_interval_s > 0, f"{prefix}.update_interval_s", "> 0", self.update_interval_s
        )
        require(
            int(self.updates_per_round) >= 0,
            f"{prefix}.updates_per_round",
            ">= 0",
            self.updates_per_round,
        )
        require(self.buffer_span_s > 0, f"{prefix}.buffer_span_s", "> 0", self.buffer_span_s)


class BaselineController(Controller):
    """Independent DDPG in reality; observes the state and its partners' previous controls."""

    kind = "baseline"
    metric_names = ("loss_actor", "loss_value", "updates")

    def __init__(
        self,
        obs_dim: int,
        dt: float,
        action_limit: float,
        ddpg: DDPGParams,
        schedule: BaselineParams,
    ):
        schedule.validate()
        self.dt = float(dt)
        self.schedule = schedule
        self.action_limit = float(action_limit)
        self.learner = DDPGLearner(
            obs_dim,
            action_limit,
            ddpg,
            buffer_size=real_steps(schedule.buffer_span_s, dt, "baseline.buffer_span_s"),
        )
        self.interval = real_steps(schedule.update_interval_s, dt, "baseline.update_interval_s")
        self._td = TensorDict({"is_init": torch.ones(1, dtype=torch.bool)}, batch_size=[])
        self._steps = 0
        self._meter = _LossMeter()

    @torch.no_grad()
    def act(self, observation: np.ndarray) -> float:
        self._td.set("observation", torch.as_tensor(observation, dtype=torch.float32))
        self._td = self.learner.policy(self._td)
        self._td.set("is_init", torch.zeros(1, dtype=torch.bool))
        return float(self._td["action"].clamp(-self.action_limit, self.action_limit))

    def observe(self, step: RealStep) -> None:
        false = torch.zeros(1, dtype=torch.bool)
        self.learner.store(
            TensorDict(
                {
                    "observation": torch.as_tensor(step.observation, dtype=torch.float32),
                    "action": torch.tensor([step.action], dtype=torch.float32),
                    "next": {
                        "observation": torch.as_tensor(step.next_observation, dtype=torch.float32),
                        "reward": torch.tensor([step.reward], dtype=torch.float32),
                        "done": false,
                        "terminated": false,
                    },
                },
                batch_size=[],
            ).unsqueeze(0)
        )
        self._steps += 1
        if self._steps % self.interval == 0:
            self._meter.add(self.learner.train(int(self.schedule.updates_per_round)))

    def log_metrics(self) -> dict[str, float]:
        out = self._meter.pop()
        out["updates"] = float(self.learner.n_updates)
        return out

    def state_dict(self) -> dict:
        return {"learner": self.learner.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.learner.load_state_dict(state["learner"])


class ScriptedController(Controller):
    """A scripted partner: its law of (real time, state)."""

    kind = "scripted"

    def __init__(
        self, dt: float, action_limit: float, dynamics: PendulumDynamics, params: ScriptedParams
    ):
        self.dt = float(dt)
        self.law = make_law(params, action_limit, dynamics)
        self.params = params
        self._steps = 0

    def act(self, observation: np.ndarray) -> float:
        return self.law(self._steps * self.dt, float(observation[0]), float(observation[1]))

    def observe(self, step: RealStep) -> None:
        self._steps += 1

    def state_dict(self) -> dict:
        return {"steps": self._steps}

    def load_state_dict(self, state: dict) -> None:
        self._steps = int(state["steps"])
