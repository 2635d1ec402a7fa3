"""Identification: a model of the partners' aggregated control, fitted online from real data.

Each real step the agent stores ``(x_k, u_p,k)``: its observation of the state
and the sum of the controls its partners applied (seen one step late). The
identification buffer keeps the last ``span_s`` seconds of reality; a trainer
fits the partner model on a share of it every ``interval_steps`` real steps.

Samplers: ``uniform``; ``cer`` (Combined Experience Replay: the newest sample
is always in the set); ``per`` (prioritized by the model's prediction error,
the paper's PER variant: no reward exists for these samples).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers import RandomSampler, Sampler

from agents.networks import make_mlp
from agents.params import require

SAMPLERS = ("cer", "uniform", "per")


@dataclass
class PartnerParams:
    """Identification hyperparameters; defaults are the paper's table."""

    enabled: bool = True  # false: the partner model predicts zero (the oblivious agent)
    cells: list[int] = field(default_factory=lambda: [16, 16, 16])  # hidden layers
    activation: str = "sigmoid"  # hidden activation
    init: str = "paper_uniform"  # paper_uniform | default
    hidden_init_bound: float = 1.0  # hidden weights U[-b, b]
    output_init_bound: float = 1e-4  # output weights U[-b, b]
    lr: float = 0.01  # Adam learning rate
    span_s: float = 100.0  # the buffer holds the last span_s seconds of reality
    sampler: str = "cer"  # cer | uniform | per
    fraction: float = 0.1  # share of the buffer drawn per identification update
    epochs: int = 4  # passes over the drawn samples per update
    minibatch: int = 20  # minibatch size
    interval_steps: int = 1  # real steps between identification updates
    per_alpha: float = 0.6  # PER priority exponent
    per_beta: float = 0.4  # PER importance-weight exponent
    error_window_s: float = 10.0  # logged error: MSE on the last error_window_s of reality

    def validate(self, prefix: str = "partner") -> None:
        def need(ok: bool, key: str, allowed: str) -> None:
            require(ok, f"{prefix}.{key}", allowed, getattr(self, key))

        need(self.sampler in SAMPLERS, "sampler", f"one of {SAMPLERS}")
        need(self.lr > 0, "lr", "> 0")
        need(self.span_s > 0, "span_s", "> 0 seconds")
        need(0 < self.fraction <= 1, "fraction", "in (0, 1]")
        need(int(self.epochs) >= 1, "epochs", "an integer >= 1")
        need(int(self.minibatch) >= 1, "minibatch", "an integer >= 1")
        need(int(self.interval_steps) >= 1, "interval_steps", "an integer >= 1")
        need(self.error_window_s > 0, "error_window_s", "> 0 seconds")
        need(self.per_alpha >= 0, "per_alpha", ">= 0")
        need(self.per_beta >= 0, "per_beta", ">= 0")


class CERSampler(RandomSampler):
    """Uniform sampling that always includes the newest sample (Zhang & Sutton, 2017).

    TorchRL has no CER sampler; this one replaces the first drawn index by the
    storage's last written index.
    """

    def sample(self, storage, batch_size: int):
        index, info = super().sample(storage, batch_size)
        newest = storage._last_cursor_index
        if newest is not None:
            index = index.clone()
            index[0] = newest
        return index, info


class ErrorPrioritizedSampler(Sampler):
    """Prioritized replay (Schaul et al., 2016) with priorities set from prediction errors.

    TorchRL's ``PrioritizedSampler`` needs its compiled segment tree, which the
    CPU wheels of torchrl 0.14 do not always ship; for buffers of a few thousand
    samples a dense priority vector and ``torch.multinomial`` are as fast. New
    samples get the highest priority seen so far. ``info["_weight"]`` holds the
    normalised importance weights ``(N p_i)^-beta / max``.
    """

    def __init__(self, capacity: int, alpha: float = 0.6, beta: float = 0.4, eps: float = 1e-6):
        self.capacity = int(capacity)
        self.alpha, self.beta, self.eps = float(alpha), float(beta), float(eps)
        self.priorities = torch.zeros(self.capacity)
        self.max_priority = 1.0

    def extend(self, index: torch.Tensor) -> None:
        self.priorities[torch.as_tensor(index).reshape(-1)] = self.max_priority

    def add(self, index: int) -> None:
        self.priorities[int(index)] = self.max_priority

    def sample(self, storage, batch_size: int):
        n = len(storage)
        if n == 0:
            raise RuntimeError("cannot sample from an empty identification buffer")
        probs = self.priorities[:n].pow(self.alpha)
        probs = probs / probs.sum()
        index = torch.multinomial(probs, batch_size, replacement=True)
        weight = (n * probs[index]).pow(-self.beta)
        return index, {"_weight": weight / weight.max(), "index": index}

    def update_priority(self, index: torch.Tensor, priority: torch.Tensor, **kwargs) -> None:
        priority = torch.as_tensor(priority, dtype=torch.float32).reshape(-1) + self.eps
        self.priorities[torch.as_tensor(index).reshape(-1)] = priority
        self.max_priority = max(self.max_priority, float(priority.max()))

    def mark_update(self, index, **kwargs) -> None:
        pass

    def _empty(self) -> None:
        self.priorities.zero_()
        self.max_priority = 1.0

    def state_dict(self) -> dict:
        return {"priorities": self.priorities.clone(), "max_priority": self.max_priority}

    def load_state_dict(self, state_dict: dict) -> None:
        self.priorities.copy_(state_dict["priorities"])
        self.max_priority = float(state_dict["max_priority"])

    def dumps(self, path) -> None:
        torch.save(self.state_dict(), f"{path}/sampler.pt")

    def loads(self, path) -> None:
        self.load_state_dict(torch.load(f"{path}/sampler.pt"))


class ZeroPartner(nn.Module):
    """The oblivious agent's partner model: no partner, zero control."""

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.zeros(*observation.shape[:-1], 1, dtype=observation.dtype)


def make_partner_model(obs_dim: int, params: PartnerParams) -> TensorDictModule:
    """``observation -> partner_action`` as a TensorDictModule (zero when disabled)."""
    if params.enabled:
        net = make_mlp(
            obs_dim,
            1,
            params.cells,
            params.activation,
            params.init,
            params.hidden_init_bound,
            params.output_init_bound,
        )
    else:
        net = ZeroPartner()
    return TensorDictModule(net, in_keys=["observation"], out_keys=["partner_action"])


class PartnerIdentifier:
    """The identification buffer, the partner model and its online trainer, for one agent."""

    def __init__(self, obs_dim: int, dt: float, params: PartnerParams):
        params.validate()
        self.params = params
        self.dt = float(dt)
        self.model = make_partner_model(obs_dim, params)
        self.capacity = max(1, round(params.span_s / self.dt))
        self.error_window = max(1, round(params.error_window_s / self.dt))
        if params.sampler == "per":
            sampler = ErrorPrioritizedSampler(self.capacity, params.per_alpha, params.per_beta)
        elif params.sampler == "cer":
            sampler = CERSampler()
        else:
            sampler = RandomSampler()
        self.buffer = ReplayBuffer(storage=LazyTensorStorage(self.capacity), sampler=sampler)
        # Fused Adam: the same update as the paper's Adam, with less per-call overhead.
        self.optim = (
            torch.optim.Adam(self.model.parameters(), lr=params.lr, fused=True)
            if params.enabled
            else None
        )
        self._net = self.model.module
        self._steps = 0
        self.n_updates = 0

    def add(self, observation: torch.Tensor, partner_action: float) -> None:
        """Store one real experience ``(x_k, u_p,k)``; train when the schedule says so."""
        self.buffer.add(
            TensorDict(
                {
                    "observation": observation.to(torch.float32),
                    "partner_action": torch.tensor([float(partner_action)]),
                },
                batch_size=[],
            )
        )
        self._steps += 1
        if self.params.enabled and self._steps % int(self.params.interval_steps) == 0:
            self.train()

    def train(self) -> float | None:
        """One identification update: ``epochs`` passes over a drawn share of the buffer."""
        n = len(self.buffer)
        if n == 0 or not self.params.enabled:
            return None
        p = self.params
        n_draw = min(n, max(int(p.minibatch), round(p.fraction * n)))
        drawn, info = self.buffer.sample(n_draw, return_info=True)
        x, y = drawn["observation"], drawn["partner_action"]
        weight = info.get("_weight")
        weight = weight.reshape(-1, 1) if weight is not None else torch.ones(n_draw, 1)
        total = 0.0
        for _ in range(int(p.epochs)):
            for chunk in torch.randperm(n_draw).split(int(p.minibatch)):
                loss = (weight[chunk] * (self._net(x[chunk]) - y[chunk]).pow(2)).mean()
                self.optim.zero_grad(set_to_none=True)
                loss.backward()
                self.optim.step()
                total = total + loss.detach()
                self.n_updates += 1
        if p.sampler == "per":
            with torch.no_grad():
                err = (self._net(x) - y).pow(2).squeeze(-1) + 1e-6
            self.buffer.update_priority(info["index"], err)
        return float(total)

    @torch.no_grad()
    def predict(self, observation: torch.Tensor) -> torch.Tensor:
        return self._net(observation.to(torch.float32))

    @torch.no_grad()
    def recent_error(self) -> float:
        """MSE of the partner model on the last ``error_window_s`` seconds of real data."""
        data = self.recent(self.error_window)
        if data is None:
            return float("nan")
        return float((self._net(data["observation"]) - data["partner_action"]).pow(2).mean())

    def recent(self, n: int) -> TensorDict | None:
        """The newest ``n`` stored experiences (fewer if the buffer holds fewer), oldest first."""
        size = len(self.buffer)
        newest = self.buffer.storage._last_cursor_index
        if size == 0 or newest is None:
            return None
        n = min(n, size)
        index = (torch.arange(newest - n + 1, newest + 1)) % self.capacity
        return self.buffer.storage[index]

    def state_dict(self) -> dict:
        return {
            "model": self.model.state_dict(),
            "optim": self.optim.state_dict() if self.optim else None,
        }

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        if self.optim is not None and state.get("optim"):
            # A copy: Optimizer.load_state_dict would keep (share) the given moment tensors.
            self.optim.load_state_dict(copy.deepcopy(state["optim"]))
