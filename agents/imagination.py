"""The internal simulation: a batched, model-based TorchRL env of the agent's view of the loop.

``ImaginedPendulumEnv`` is a ``ModelBasedEnvBase`` whose world model is the
agent's partner model followed by the true dynamics and the agent's own reward
(both from ``pal_zoo``, the code reality runs). ``batch_size=[B]`` imagined
pendulums step at once. Imagined episodes last ``episode_steps`` steps and end
truncated (never terminated: the task is continuing), then restart from the
reset distribution (uniform, the paper) or partly from states of recent
reality (:meth:`ImaginedPendulumEnv.set_reality_states`).

Keys: ``observation`` ``[B, 2]`` = (phi wrapped, omega), ``action`` ``[B, 1]``
(own control), ``reward`` ``[B, 1]``, ``step_count``, ``is_init`` (true after a reset; TorchRL's
OU noise restarts there), ``done``/``terminated``/``truncated``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs.model_based import ModelBasedEnvBase

from agents.params import require
from pal_zoo.dynamics import PendulumDynamics, wrap_angle
from pal_zoo.rewards import AngleReward


@dataclass
class ImaginationParams:
    """The internal simulation's schedule: how much imagined data and learning per real second.

    Every ``round_interval_s`` of real time the agent runs one round:
    ``steps_per_round`` steps of ``n_envs`` imagined pendulums, with
    ``updates_per_round`` DDPG updates spread evenly between the steps. The paper:
    one 200-step episode (B=1) every 0.1 s, one update per imagined step.
    """

    n_envs: int = 1  # imagined pendulums stepped at once (B)
    episode_steps: int = 200  # imagined episode length (10 s of simulated time)
    round_interval_s: float = 0.1  # real seconds between rounds
    steps_per_round: int = 200  # imagined steps per round
    updates_per_round: int = 200  # DDPG updates per round
    buffer_span_s: float = 10.0  # the RL buffer holds the imagined data of the last span of reality
    reality_start_fraction: float = 0.0  # share of episodes starting from recent real states

    def validate(self, prefix: str = "imagination") -> None:
        def need(ok: bool, key: str, allowed: str) -> None:
            require(ok, f"{prefix}.{key}", allowed, getattr(self, key))

        for key in ("n_envs", "episode_steps", "steps_per_round"):
            need(int(getattr(self, key)) >= 1, key, "an integer >= 1")
        need(int(self.updates_per_round) >= 0, "updates_per_round", "an integer >= 0")
        need(self.round_interval_s > 0, "round_interval_s", "> 0 seconds")
        need(self.buffer_span_s > 0, "buffer_span_s", "> 0 seconds")
        need(0 <= self.reality_start_fraction <= 1, "reality_start_fraction", "in [0, 1]")

    def buffer_size(self) -> int:
        """Imagined transitions produced during ``buffer_span_s`` of reality."""
        rounds = max(1.0, self.buffer_span_s / self.round_interval_s)
        return max(1, round(rounds * self.steps_per_round * self.n_envs))


class PendulumStep(nn.Module):
    """``(x, u_own, u_partner) -> (x', r_own)`` with pal_zoo's dynamics and reward."""

    def __init__(
        self,
        dynamics: PendulumDynamics,
        reward: AngleReward,
        action_limit: float,
        partner_limit: float,
    ):
        super().__init__()
        self.dynamics = dynamics
        self.reward = reward
        self.action_limit = float(action_limit)
        self.partner_limit = float(partner_limit)

    def forward(
        self, observation: torch.Tensor, action: torch.Tensor, partner_action: torch.Tensor
    ):
        u_own = action.clamp(-self.action_limit, self.action_limit)
        u_partner = partner_action.clamp(-self.partner_limit, self.partner_limit)
        reward = self.reward(observation[..., 0], observation[..., 1], u_own[..., 0])
        nxt = self.dynamics.step(observation, torch.cat((u_own, u_partner), dim=-1))
        nxt = torch.stack((wrap_angle(nxt[..., 0]), nxt[..., 1]), dim=-1)
        return nxt, reward.unsqueeze(-1)


class ImaginedPendulumEnv(ModelBasedEnvBase):
    """B imagined shared pendulums, as one agent models them."""

    def __init__(
        self,
        dynamics: PendulumDynamics,
        reward: AngleReward,
        partner_model: TensorDictModule,
        action_limit: float,
        partner_limit: float,
        batch_size: int = 1,
        episode_steps: int = 200,
        reset_phi_range: tuple[float, float] = (-math.pi, math.pi),
        reset_omega_range: tuple[float, float] = (-8.0, 8.0),
        reality_start_fraction: float = 0.0,
        seed: int | None = None,
    ):
        if int(batch_size) < 1:
            raise ValueError(f"imagination batch_size must be >= 1, got {batch_size}")
        if int(episode_steps) < 1:
            raise ValueError(f"imagination episode_steps must be >= 1, got {episode_steps}")
        if not 0.0 <= reality_start_fraction <= 1.0:
            raise ValueError(
                f"reality_start_fraction must be in [0, 1], got {reality_start_fraction}"
            )
        step = TensorDictModule(
            PendulumStep(dynamics, reward, action_limit, partner_limit),
            in_keys=["observation", "action", "partner_action"],
            out_keys=["observation", "reward"],
        )
        world_model = TensorDictSequential(partner_model, step)
        super().__init__(world_model, batch_size=torch.Size([int(batch_size)]))
        self._partner_net = partner_model.module
        self._step_net = step.module
        b = self.batch_size
        omega_bound = dynamics.max_speed if dynamics.preset == "gym" else math.inf
        self.observation_spec = Composite(
            observation=Bounded(
                torch.tensor([-math.pi, -omega_bound]).expand(*b, 2),
                torch.tensor([math.pi, omega_bound]).expand(*b, 2),
                shape=(*b, 2),
            ),
            step_count=Unbounded(shape=(*b, 1), dtype=torch.int64),
            # True right after a reset: TorchRL's OU noise restarts where it is set.
            is_init=Categorical(2, shape=(*b, 1), dtype=torch.bool),
            shape=b,
        )
        self.state_spec = Composite(step_count=Unbounded(shape=(*b, 1), dtype=torch.int64), shape=b)
        self.action_spec = Bounded(-action_limit, action_limit, shape=(*b, 1))
        self.reward_spec = Unbounded(shape=(*b, 1))
        flag = Categorical(2, shape=(*b, 1), dtype=torch.bool)
        self.full_done_spec = Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=b
        )
        self.episode_steps = int(episode_steps)
        self.reset_phi_range = tuple(reset_phi_range)
        self.reset_omega_range = tuple(reset_omega_range)
        self.reality_start_fraction = float(reality_start_fraction)
        self._reality_states: torch.Tensor | None = None
        self._gen = torch.Generator().manual_seed(
            int(seed) if seed is not None else int(torch.randint(2**31, ()).item())
        )

    def set_reality_states(self, states: torch.Tensor | None) -> None:
        """States ``[M, 2]`` that a ``reality_start_fraction`` of new episodes start from."""
        self._reality_states = None if states is None or len(states) == 0 else states.float()

    def sample_start_states(self, n: int) -> torch.Tensor:
        lo_phi, hi_phi = self.reset_phi_range
        lo_om, hi_om = self.reset_omega_range
        u = torch.rand(n, 2, generator=self._gen)
        states = torch.stack(
            (lo_phi + (hi_phi - lo_phi) * u[:, 0], lo_om + (hi_om - lo_om) * u[:, 1]), dim=-1
        )
        if self._reality_states is not None and self.reality_start_fraction > 0:
            pick = torch.rand(n, generator=self._gen) < self.reality_start_fraction
            idx = torch.randint(len(self._reality_states), (n,), generator=self._gen)
            states = torch.where(pick.unsqueeze(-1), self._reality_states[idx], states)
        return states

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        # Fresh starts for every pendulum: on a partial reset TorchRL's ``reset`` keeps the
        # entries ``_reset`` does not flag, so no masking is needed here.
        b = self.batch_size
        obs = self.sample_start_states(b.numel()).reshape(*b, 2)
        count = torch.zeros(*b, 1, dtype=torch.int64)
        false = torch.zeros(*b, 1, dtype=torch.bool)
        is_init = torch.ones(*b, 1, dtype=torch.bool)
        return TensorDict(
            {
                "observation": obs,
                "step_count": count,
                "is_init": is_init,
                "done": false,
                "terminated": false.clone(),
                "truncated": false.clone(),
            },
            batch_size=b,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        # The world model's two modules called on tensors directly: the same maths as
        # ``self.world_model(tensordict)`` (tested equal) without its tensordict bookkeeping.
        obs = tensordict.get("observation")
        next_obs, reward = self._step_net(obs, tensordict.get("action"), self._partner_net(obs))
        count = tensordict.get("step_count") + 1
        truncated = count >= self.episode_steps
        return TensorDict(
            {
                "observation": next_obs,
                "reward": reward,
                "step_count": count,
                "is_init": torch.zeros_like(truncated),
                "done": truncated,
                "terminated": torch.zeros_like(truncated),
                "truncated": truncated,
            },
            batch_size=self.batch_size,
        )

    def start_from(self, states: torch.Tensor) -> TensorDictBase:
        """A reset tensordict starting every imagined pendulum at ``states`` ``[B, 2]``."""
        td = self.reset()
        td.set("observation", states.reshape(*self.batch_size, 2).float())
        return td

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self._gen.manual_seed(int(seed))
