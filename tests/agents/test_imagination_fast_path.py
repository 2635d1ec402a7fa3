"""The imagination env's direct step equals its TorchRL world model on the same inputs."""

import torch
from tensordict import TensorDict

from agents.imagination import ImaginedPendulumEnv
from agents.partner import PartnerParams, make_partner_model
from pal_zoo import PendulumDynamics, make_reward


def test_direct_step_equals_world_model():
    torch.manual_seed(0)
    for preset in ("paper", "gym"):
        partner = make_partner_model(2, PartnerParams(output_init_bound=1.0))
        env = ImaginedPendulumEnv(
            PendulumDynamics(preset=preset),
            make_reward("cooperative"),
            partner,
            action_limit=5.0,
            partner_limit=5.0,
            batch_size=16,
        )
        td = env.reset()
        td.set("action", torch.rand(16, 1) * 14 - 7)  # some beyond the limit
        by_model = env.world_model(td.select("observation", "action").clone())
        by_step = env._step(td.clone())
        assert torch.equal(by_step["observation"], by_model["observation"])
        assert torch.equal(by_step["reward"], by_model["reward"])
        assert by_model["partner_action"].abs().max() > 0  # the partner model took part


def test_world_model_uses_pal_zoo_dynamics_and_reward():
    dyn, reward = PendulumDynamics(), make_reward("cooperative")
    partner = make_partner_model(2, PartnerParams(enabled=False))
    env = ImaginedPendulumEnv(dyn, reward, partner, 5.0, 5.0, batch_size=2)
    obs = torch.tensor([[0.3, -1.0], [3.0, 2.0]])
    td = TensorDict(
        {
            "observation": obs,
            "action": torch.tensor([[2.0], [9.0]]),
            "step_count": torch.zeros(2, 1, dtype=torch.int64),
        },
        [2],
    )
    out = env._step(td)
    u = torch.tensor([[2.0, 0.0], [5.0, 0.0]])  # own control clipped to 5, partner zero
    expected = dyn.step(obs, u)
    assert torch.allclose(out["observation"][:, 1], expected[:, 1])
    assert torch.allclose(out["reward"].squeeze(-1), reward(obs[:, 0], obs[:, 1], u[:, 0]))
