"""The internal simulation: TorchRL env checks, episode handling, and agreement with reality.

With the partner's true law plugged in as the partner model, the imagined
pendulum is reality as the agent sees it: same dynamics code, same reward.
Measured here (B = 8 random starts and random own controls, 100 steps, float32
imagination against the float64 real env): one-step disagreement from the same
state at most 4.8e-7; open-loop over all 100 steps at most 8.6e-6 (paper) and
1.2e-5 (gym) in the state and 2.6e-5 in the reward. Bounds: 1e-5 one-step,
1e-4 open-loop state, 2e-4 reward.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs.utils import check_env_specs, step_mdp

from agents.imagination import ImaginationParams, ImaginedPendulumEnv
from agents.partner import PartnerParams, make_partner_model
from agents.scripted import ScriptedParams, make_law
from pal_zoo import shared_pendulum_v0
from pal_zoo.dynamics import PendulumDynamics
from pal_zoo.rewards import make_reward

torch.set_num_threads(1)

LIMIT = 5.0
GAIN_PHI, GAIN_OMEGA = 2.0, 0.5


class TanhFeedback(nn.Module):
    """agents.scripted's ``tanh_feedback`` law in torch ops: -limit tanh(k_phi sin phi + k_w omega)."""

    def __init__(self, limit: float, gain_phi: float, gain_omega: float):
        super().__init__()
        self.limit, self.gain_phi, self.gain_omega = limit, gain_phi, gain_omega

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        phi, omega = observation[..., :1], observation[..., 1:2]
        return -self.limit * torch.tanh(self.gain_phi * torch.sin(phi) + self.gain_omega * omega)


def true_partner_model() -> TensorDictModule:
    return TensorDictModule(
        TanhFeedback(LIMIT, GAIN_PHI, GAIN_OMEGA),
        in_keys=["observation"],
        out_keys=["partner_action"],
    )


def make_env(preset="paper", batch=1, episode_steps=200, partner=None, **kw) -> ImaginedPendulumEnv:
    return ImaginedPendulumEnv(
        PendulumDynamics(preset=preset),
        make_reward("cooperative"),
        partner if partner is not None else make_partner_model(2, PartnerParams()),
        action_limit=LIMIT,
        partner_limit=LIMIT,
        batch_size=batch,
        episode_steps=episode_steps,
        seed=0,
        **kw,
    )


@pytest.mark.parametrize("batch", [1, 8])
@pytest.mark.parametrize("preset", ["paper", "gym"])
def test_check_env_specs(batch, preset):
    env = make_env(preset, batch)
    check_env_specs(env)
    td = env.rollout(5)
    assert td.batch_size == (batch, 5)
    assert td["next", "reward"].shape == (batch, 5, 1)


def test_disabled_partner_env_passes_specs():
    check_env_specs(make_env(partner=make_partner_model(2, PartnerParams(enabled=False))))


def test_episodes_truncate_and_restart():
    env = make_env(batch=3, episode_steps=4)
    td = env.rollout(10, break_when_any_done=False)
    counts = td["step_count"][0, :, 0].tolist()
    assert counts == [0, 1, 2, 3, 0, 1, 2, 3, 0, 1]
    assert td["is_init"][0, :, 0].tolist() == [c == 0 for c in counts]
    next_counts = td["next", "step_count"][0, :, 0].tolist()
    truncated = td["next", "truncated"][0, :, 0].tolist()
    assert truncated == [c == 4 for c in next_counts]
    assert torch.equal(td["next", "done"], td["next", "truncated"])
    assert not td["next", "terminated"].any()  # continuing task: never terminated
    # A restart draws a new state, not the truncated episode's last one.
    assert not torch.allclose(td["observation"][:, 4], td["next", "observation"][:, 3])


def test_start_states_follow_the_reset_ranges():
    env = make_env(batch=512, reset_phi_range=(-0.5, 0.5), reset_omega_range=(1.0, 2.0))
    obs = env.reset()["observation"]
    assert obs[:, 0].min() >= -0.5 and obs[:, 0].max() <= 0.5
    assert obs[:, 1].min() >= 1.0 and obs[:, 1].max() <= 2.0
    assert obs[:, 0].std() > 0.2  # spread over the range, not a constant
    full = make_env(batch=512).reset()["observation"]
    assert full[:, 0].abs().max() > 3.0 and full[:, 1].abs().max() > 7.0


def test_reality_start_fraction_one_starts_from_given_states():
    env = make_env(batch=64, reality_start_fraction=1.0)
    given = torch.tensor([[0.1, 0.2], [-1.0, 3.0], [2.5, -4.0]])
    env.set_reality_states(given)
    for _ in range(3):
        obs = env.reset()["observation"]
        match = (obs.unsqueeze(1) == given.unsqueeze(0)).all(-1)
        assert match.any(1).all()  # every start is one of the given states
        assert match.any(0).all()  # and all of them are used
    # Fraction 0 ignores them; no states given falls back to the reset distribution.
    env0 = make_env(batch=64, reality_start_fraction=0.0)
    env0.set_reality_states(given)
    obs = env0.reset()["observation"]
    assert not (obs.unsqueeze(1) == given.unsqueeze(0)).all(-1).any()
    env.set_reality_states(None)
    obs = env.reset()["observation"]
    assert not (obs.unsqueeze(1) == given.unsqueeze(0)).all(-1).any()


def test_reality_start_fraction_half_mixes():
    env = make_env(batch=2000, reality_start_fraction=0.5)
    env.set_reality_states(torch.tensor([[0.25, 0.5]]))
    obs = env.reset()["observation"]
    share = float((obs == torch.tensor([0.25, 0.5])).all(-1).float().mean())
    assert 0.45 < share < 0.55


def test_partial_reset_only_resets_masked_envs():
    env = make_env(batch=6, episode_steps=50)
    td = env.reset()
    for _ in range(3):
        td["action"] = torch.full((6, 1), 1.0)
        td = step_mdp(env.step(td))
    assert (td["step_count"] == 3).all()
    before = td["observation"].clone()
    mask = torch.tensor([True, False, True, False, False, True]).unsqueeze(-1)
    td["_reset"] = mask
    out = env.reset(td)
    keep = ~mask.squeeze(-1)
    assert torch.equal(out["observation"][keep], before[keep])
    assert not torch.isclose(out["observation"][~keep], before[~keep]).all(-1).any()
    assert out["step_count"][keep].eq(3).all() and out["step_count"][~keep].eq(0).all()
    assert torch.equal(out["is_init"], mask)


def test_start_from_sets_every_state():
    env = make_env(batch=4)
    states = torch.tensor([[0.1, 0.0], [1.0, -2.0], [-3.0, 4.0], [3.1, 8.0]])
    td = env.start_from(states)
    assert torch.equal(td["observation"], states)
    td["action"] = torch.zeros(4, 1)
    nxt = env.step(td)["next", "observation"]
    assert not torch.equal(nxt, states)


def wrapped_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.abs(a - b)
    d[..., 0] = np.minimum(d[..., 0], 2 * math.pi - d[..., 0])
    return d


@pytest.mark.parametrize("preset", ["paper", "gym"])
def test_true_partner_imagination_matches_reality(preset):
    """8 real pendulums (agent_1 scripted tanh_feedback) against one B=8 imagined env."""
    n, steps = 8, 100
    rng = np.random.default_rng(1)
    starts = np.stack((rng.uniform(-math.pi, math.pi, n), rng.uniform(-8, 8, n)), -1)
    controls = rng.uniform(-1.2 * LIMIT, 1.2 * LIMIT, (steps, n))  # beyond the limit: clipped
    reals = [shared_pendulum_v0.parallel_env(n_agents=2, dynamics=preset) for _ in range(n)]
    law = make_law(
        ScriptedParams(law="tanh_feedback", gain_phi=GAIN_PHI, gain_omega=GAIN_OMEGA),
        LIMIT,
        reals[0].dynamics,
    )
    obs = [env.reset(options={"state": s})[0] for env, s in zip(reals, starts)]
    imagined = make_env(preset, n, episode_steps=1000, partner=true_partner_model())
    td = imagined.start_from(torch.as_tensor(starts, dtype=torch.float32))
    one_step = make_env(preset, n, episode_steps=1000, partner=true_partner_model())
    # The control: an agent that ignores its partner (zero model) is visibly off after one step.
    oblivious = make_env(
        preset, n, episode_steps=1000, partner=make_partner_model(2, PartnerParams(enabled=False))
    )
    worst_open, worst_one, worst_reward, worst_oblivious = 0.0, 0.0, 0.0, 0.0
    for k in range(steps):
        real_before = np.stack([o["agent_0"] for o in obs])
        rewards, after = [], []
        for i, env in enumerate(reals):
            p = obs[i]["agent_1"]
            actions = {
                "agent_0": np.array([controls[k, i]]),
                "agent_1": np.array([law(k * 0.05, float(p[0]), float(p[1]))]),
            }
            obs[i], rew, _, _, _ = env.step(actions)
            rewards.append(rew["agent_0"])
            after.append(obs[i]["agent_0"])
        after = np.stack(after)
        action = torch.as_tensor(controls[k], dtype=torch.float32).unsqueeze(-1)
        # Open loop: the imagined pendulums run on their own for all 100 steps.
        td["action"] = action
        td = imagined.step(td)
        worst_open = max(worst_open, wrapped_diff(td["next", "observation"].numpy(), after).max())
        worst_reward = max(
            worst_reward,
            float(np.abs(td["next", "reward"][:, 0].numpy() - np.array(rewards)).max()),
        )
        td = step_mdp(td)
        # One step from reality's (float32) state.
        td1 = one_step.start_from(torch.as_tensor(real_before))
        td1["action"] = action
        nxt = one_step.step(td1)["next", "observation"].numpy()
        worst_one = max(worst_one, wrapped_diff(nxt, after).max())
        td0 = oblivious.start_from(torch.as_tensor(real_before))
        td0["action"] = action
        nxt0 = oblivious.step(td0)["next", "observation"].numpy()
        worst_oblivious = max(worst_oblivious, wrapped_diff(nxt0, after).max())
    print(
        f"{preset}: one-step {worst_one:.2e}, open-loop {worst_open:.2e}, reward {worst_reward:.2e}"
    )
    assert worst_one < 1e-5
    assert worst_open < 1e-4
    assert worst_reward < 2e-4
    assert worst_oblivious > 0.1


def test_partner_model_feeds_the_dynamics():
    """Imagined next state = dynamics(x, [own, clip(partner prediction)])."""
    env = make_env(batch=4, partner=true_partner_model())
    states = torch.tensor([[0.3, 1.0], [-2.0, -3.0], [3.0, 6.0], [1.0, -7.0]])
    td = env.start_from(states)
    td["action"] = torch.tensor([[1.0], [-7.0], [0.0], [4.0]])
    nxt = env.step(td)["next", "observation"]
    partner = TanhFeedback(LIMIT, GAIN_PHI, GAIN_OMEGA)(states)
    own = td["action"].clamp(-LIMIT, LIMIT)
    expect = PendulumDynamics().step(states, torch.cat((own, partner), -1))
    torch.testing.assert_close(nxt[:, 1], expect[:, 1])
    torch.testing.assert_close(torch.sin(nxt[:, 0]), torch.sin(expect[:, 0]))
    assert nxt[:, 0].abs().max() <= math.pi  # phi wrapped


def test_imagination_params_buffer_size_and_validation():
    p = ImaginationParams()
    assert p.buffer_size() == 20000  # 10 s / 0.1 s * 200 steps * 1 env (the paper)
    assert ImaginationParams(n_envs=8, steps_per_round=25).buffer_size() == 20000
    for key, value in [("n_envs", 0), ("round_interval_s", 0.0), ("reality_start_fraction", 2.0)]:
        with pytest.raises(ValueError, match=rf"imagination\.{key} must be"):
            ImaginationParams(**{key: value}).validate()
    with pytest.raises(ValueError, match="reality_start_fraction"):
        make_env(reality_start_fraction=1.5)
