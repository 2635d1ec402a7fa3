"""The DDPG losses of ``torchrl.objectives.DDPGLoss``, computed with plain tensor maths.

This replaces one measured hot spot: ``DDPGLoss.forward`` spends most of its
time in tensordict bookkeeping (selecting keys, swapping functional parameters
in and out of modules), not in arithmetic, and the paper's budget needs about
100 updates per real step. ``FusedDDPGUpdate`` reads the *same* parameter
tensors the loss module owns (online and target), runs the MLP layers with
``torch.nn.functional.linear`` and returns the same two losses. The optimisers,
the replay buffer, the tensordict batches and the soft update are unchanged.
``tests/agents/test_ddpg.py`` proves both losses and their gradients equal to
``DDPGLoss`` on the same inputs.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn

from agents.networks import ScaledTanh


def _layer_plan(module: nn.Module, params: TensorDictBase) -> list:
    """Pair the module's Linear layers and activations with tensors of ``params`` (same order)."""
    tensors = list(params.values(True, True))
    plan: list = []
    k = 0
    for m in module.modules():
        if isinstance(m, nn.Linear):
            plan.append(("linear", k, k + 1))
            k += 2
        elif isinstance(m, ScaledTanh):
            plan.append(("scaled_tanh", m.limit))
        elif not list(m.children()) and not isinstance(m, nn.Identity):
            plan.append(("act", m))
    if k != len(tensors):
        raise RuntimeError(f"expected {k} parameter tensors, found {len(tensors)}")
    return plan


def _forward_fn(plan: list) -> Callable[[list[torch.Tensor], torch.Tensor], torch.Tensor]:
    def forward(tensors: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
        for step in plan:
            if step[0] == "linear":
                x = F.linear(x, tensors[step[1]], tensors[step[2]])
            elif step[0] == "scaled_tanh":
                x = step[1] * torch.tanh(x)
            else:
                x = step[1](x)
        return x

    return forward


class FusedDDPGUpdate:
    """Computes ``(loss_actor, loss_value)`` exactly as ``DDPGLoss`` with a TD(0) estimator."""

    def __init__(self, learner) -> None:
        loss = learner.loss
        self.gamma = float(learner.params.gamma)
        actor_module = learner.actor.module
        critic_module = learner.critic.module
        self.actor_fwd = _forward_fn(_layer_plan(actor_module, loss.actor_network_params))
        self.critic_fwd = _forward_fn(_layer_plan(critic_module, loss.value_network_params))
        self.actor = list(loss.actor_network_params.values(True, True))
        self.critic = list(loss.value_network_params.values(True, True))
        self.target_actor = list(loss.target_actor_network_params.values(True, True))
        self.target_critic = list(loss.target_value_network_params.values(True, True))

    def losses(self, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        obs = batch["observation"]
        action = batch["action"]
        next_obs = batch["next", "observation"]
        reward = batch["next", "reward"]
        not_terminated = (~batch["next", "terminated"]).to(reward.dtype)
        with torch.no_grad():
            next_action = self.actor_fwd(self.target_actor, next_obs)
            next_q = self.critic_fwd(self.target_critic, torch.cat((next_obs, next_action), -1))
            target = reward + self.gamma * not_terminated * next_q
        q = self.critic_fwd(self.critic, torch.cat((obs, action), -1))
        loss_value = (q - target).pow(2).mean()
        detached_critic = [t.detach() for t in self.critic]
        q_pi = self.critic_fwd(
            detached_critic, torch.cat((obs, self.actor_fwd(self.actor, obs)), -1)
        )
        loss_actor = -q_pi.mean()
        return loss_actor, loss_value
