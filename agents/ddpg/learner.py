"""A DDPG learner built from TorchRL parts, used on real data (baseline) or imagined data (PAL).

The learner owns an actor, a critic, their targets (inside ``DDPGLoss``), two
Adam optimisers, a tensordict replay buffer and an exploration module. The
update step, :meth:`DDPGLearner.update`, takes one batch and is the only thing
benchmarks and the imagination learner call.

Tensordict keys are TorchRL's defaults: ``observation``, ``action``,
``("next", "observation" | "reward" | "done" | "terminated")``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers import RandomSampler
from torchrl.modules import AdditiveGaussianModule, OrnsteinUhlenbeckProcessModule, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from agents.networks import ScaledTanh, make_mlp
from agents.params import require

NOISES = ("ou", "gaussian", "none")
ACTOR_OUTPUTS = ("linear", "tanh")
UPDATE_BACKENDS = ("torchrl", "fused")


@dataclass
class DDPGParams:
    """DDPG hyperparameters; defaults are the paper's appendix table."""

    actor_cells: list[int] = field(default_factory=lambda: [16, 16, 16])  # actor hidden layers
    critic_cells: list[int] = field(default_factory=lambda: [32, 32, 32])  # critic hidden layers
    activation: str = "sigmoid"  # hidden activation: sigmoid | relu | tanh | elu
    actor_output: str = (
        "linear"  # linear (paper; clipped when applied) | tanh (scaled to the limit)
    )
    init: str = "paper_uniform"  # paper_uniform: weights U[-b, b], biases 0 | default: PyTorch's
    init_bound: float = 1.0  # b of paper_uniform, every layer
    actor_lr: float = 1e-3  # Adam learning rate of the actor
    critic_lr: float = 1e-3  # Adam learning rate of the critic
    grad_clip: float = 1.0  # max gradient norm per network (0 disables)
    fused_adam: bool = True  # torch's fused Adam kernel (same maths, less overhead)
    gamma: float = 0.99  # discount factor
    tau: float = 0.001  # target network update rate
    batch_size: int = 32  # minibatch size of one update
    warmup: int = 100  # transitions in the buffer before the first update
    noise: str = "ou"  # exploration: ou | gaussian | none
    ou_theta: float = 0.15  # OU mean reversion (textbook process: dt = 1, no annealing)
    ou_sigma: float = 0.3  # OU noise scale, in units of control
    gaussian_sigma: float = 0.3  # Gaussian noise std, as a fraction of the control limit
    update_backend: str = (
        "torchrl"  # torchrl: DDPGLoss | fused: the same maths, hand-fused (tested equal)
    )

    def validate(self, prefix: str = "ddpg") -> None:
        def need(ok: bool, key: str, allowed: str, value) -> None:
            require(ok, f"{prefix}.{key}", allowed, value)

        need(self.noise in NOISES, "noise", f"one of {NOISES}", self.noise)
        need(
            self.actor_output in ACTOR_OUTPUTS,
            "actor_output",
            f"one of {ACTOR_OUTPUTS}",
            self.actor_output,
        )
        need(
            self.update_backend in UPDATE_BACKENDS,
            "update_backend",
            f"one of {UPDATE_BACKENDS}",
            self.update_backend,
        )
        for key in ("actor_lr", "critic_lr", "init_bound", "ou_sigma", "gaussian_sigma"):
            need(getattr(self, key) > 0, key, "> 0", getattr(self, key))
        need(0 < self.tau <= 1, "tau", "in (0, 1]", self.tau)
        need(0 <= self.gamma < 1, "gamma", "in [0, 1)", self.gamma)
        need(self.grad_clip >= 0, "grad_clip", ">= 0", self.grad_clip)
        need(0 <= self.ou_theta <= 1, "ou_theta", "in [0, 1]", self.ou_theta)
        need(int(self.batch_size) >= 1, "batch_size", "an integer >= 1", self.batch_size)
        need(self.warmup >= 0, "warmup", ">= 0", self.warmup)
        for key in ("actor_cells", "critic_cells"):
            cells = list(getattr(self, key))
            need(
                len(cells) >= 1 and all(int(c) >= 1 for c in cells),
                key,
                "a non-empty list of positive layer sizes",
                cells,
            )


class DDPGLearner:
    """Actor-critic with targets, optimisers, replay buffer and exploration for one agent."""

    def __init__(
        self, obs_dim: int, action_limit: float, params: DDPGParams, buffer_size: int = 20000
    ):
        """``buffer_size`` (transitions) comes from the controller's span in real seconds."""
        params.validate()
        if int(buffer_size) < 1:
            raise ValueError(f"replay buffer size must be >= 1 transition, got {buffer_size}")
        self.params = params
        self.action_limit = float(action_limit)
        self.action_spec = Bounded(-self.action_limit, self.action_limit, shape=(1,))
        actor_net = make_mlp(
            obs_dim,
            1,
            params.actor_cells,
            params.activation,
            params.init,
            params.init_bound,
            params.init_bound,
        )
        if params.actor_output == "tanh":
            actor_net = nn.Sequential(actor_net, ScaledTanh(self.action_limit))
        self.actor = TensorDictModule(actor_net, in_keys=["observation"], out_keys=["action"])
        critic_net = make_mlp(
            obs_dim + 1,
            1,
            params.critic_cells,
            params.activation,
            params.init,
            params.init_bound,
            params.init_bound,
        )
        self.critic = ValueOperator(critic_net, in_keys=["observation", "action"])
        self.loss = DDPGLoss(
            self.actor, self.critic, delay_actor=True, delay_value=True, loss_function="l2"
        )
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=params.gamma)
        # TorchRL's updater, kept as the reference (it also initialises the targets to the
        # online weights); soft_update() replaces its step() on the hot path.
        self.target_updater = SoftUpdate(self.loss, tau=params.tau)
        self.actor_params = list(self.loss.actor_network_params.values(True, True))
        self.critic_params = list(self.loss.value_network_params.values(True, True))
        self.actor_optim = torch.optim.Adam(
            self.actor_params, lr=params.actor_lr, fused=params.fused_adam
        )
        self.critic_optim = torch.optim.Adam(
            self.critic_params, lr=params.critic_lr, fused=params.fused_adam
        )
        self._targets = list(self.loss.target_actor_network_params.values(True, True)) + list(
            self.loss.target_value_network_params.values(True, True)
        )
        self._sources = self.actor_params + self.critic_params
        self.replay_buffer = ReplayBuffer(
            storage=LazyTensorStorage(int(buffer_size)),
            sampler=RandomSampler(),
            batch_size=int(params.batch_size),
        )
        self.exploration = self._make_exploration()
        self.policy = (
            TensorDictSequential(self.actor, self.exploration)
            if self.exploration is not None
            else self.actor
        )
        self.n_updates = 0
        if params.update_backend == "fused":
            from agents.ddpg.fused_update import FusedDDPGUpdate

            self._fused = FusedDDPGUpdate(self)
        else:
            self._fused = None

    def _make_exploration(self):
        p = self.params
        if p.noise == "ou":
            # The textbook OU process: dt = 1 and no annealing (TorchRL's defaults differ).
            return OrnsteinUhlenbeckProcessModule(
                spec=self.action_spec.clone(),
                theta=p.ou_theta,
                sigma=p.ou_sigma,
                dt=1.0,
                eps_init=1.0,
                eps_end=1.0,
                safe=True,
            )
        if p.noise == "gaussian":
            sigma = p.gaussian_sigma * self.action_limit
            return AdditiveGaussianModule(
                spec=self.action_spec.clone(),
                sigma_init=sigma,
                sigma_end=sigma,
                mean=0.0,
                std=1.0,
                safe=True,
            )
        return None

    # ----- acting ---------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, observation: torch.Tensor) -> torch.Tensor:
        """The deterministic control law, clipped to the limit (what reality gets from a PAL)."""
        td = TensorDict({"observation": observation}, batch_size=observation.shape[:-1])
        return self.actor(td)["action"].clamp(-self.action_limit, self.action_limit)

    # ----- learning -------------------------------------------------------------------------
    def store(self, transitions: TensorDictBase) -> None:
        """Add transitions (a tensordict with a leading batch dim) to the replay buffer."""
        self.replay_buffer.extend(transitions)

    @property
    def ready(self) -> bool:
        return len(self.replay_buffer) >= max(self.params.warmup, 1)

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """One DDPG step on ``batch``: critic and actor Adam steps, then the soft target update."""
        if self._fused is not None:
            loss_actor, loss_value = self._fused.losses(batch)
        else:
            out = self.loss(batch)
            loss_actor, loss_value = out["loss_actor"], out["loss_value"]
        self.actor_optim.zero_grad(set_to_none=True)
        self.critic_optim.zero_grad(set_to_none=True)
        # The actor loss sees detached critic params, so one backward fills both grads.
        (loss_actor + loss_value).backward()
        if self.params.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.actor_params, self.params.grad_clip, foreach=True)
            torch.nn.utils.clip_grad_norm_(self.critic_params, self.params.grad_clip, foreach=True)
        self.actor_optim.step()
        self.critic_optim.step()
        self.soft_update()
        self.n_updates += 1
        return {"loss_actor": loss_actor.detach(), "loss_value": loss_value.detach()}

    @torch.no_grad()
    def soft_update(self) -> None:
        """``target <- (1 - tau) target + tau source`` in one foreach call.

        Same targets as TorchRL's ``SoftUpdate.step()`` (tested), at a fraction of its cost.
        """
        torch._foreach_lerp_(self._targets, self._sources, self.params.tau)

    def train(self, n_updates: int) -> dict[str, float]:
        """Run ``n_updates`` updates on fresh minibatches; mean losses, or {} before warm-up."""
        if n_updates <= 0 or not self.ready:
            return {}
        actor_sum = value_sum = 0.0
        for _ in range(n_updates):
            out = self.update(self.replay_buffer.sample())
            actor_sum = actor_sum + out["loss_actor"]
            value_sum = value_sum + out["loss_value"]
        return {
            "loss_actor": float(actor_sum) / n_updates,
            "loss_value": float(value_sum) / n_updates,
        }

    def q_value(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``Q(observation, action)`` of the online critic, no gradients."""
        with torch.no_grad():
            td = TensorDict(
                {"observation": observation, "action": action}, batch_size=observation.shape[:-1]
            )
            return self.critic(td)["state_action_value"]

    def state_dict(self) -> dict:
        return {
            "loss": self.loss.state_dict(),
            "actor_optim": self.actor_optim.state_dict(),
            "critic_optim": self.critic_optim.state_dict(),
            "n_updates": self.n_updates,
        }

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        # Optimizer.load_state_dict keeps the given moment tensors (no copy): without the
        # deepcopy a state taken from another live learner would be shared with it.
        self.actor_optim.load_state_dict(copy.deepcopy(state["actor_optim"]))
        self.critic_optim.load_state_dict(copy.deepcopy(state["critic_optim"]))
        self.n_updates = int(state["n_updates"])
