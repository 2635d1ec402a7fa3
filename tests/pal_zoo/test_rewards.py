"""The reward registry: values on hand-computed points, make_reward, errors, torch == numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from pal_zoo import shared_pendulum_v0
from pal_zoo.rewards import REWARDS, AngleReward, make_reward

Q = math.pi / 4


def test_registry_names():
    assert set(REWARDS) == {"cooperative", "diff_goal_symmetric", "diff_goal_positive"}
    for name, reward in REWARDS.items():
        assert isinstance(reward, AngleReward)
        assert reward.name == name


@pytest.mark.parametrize(
    "name, phi, omega, u, expected",
    [
        # cooperative: -phi^2 - 0.1 omega^2 - 0.01 u^2
        ("cooperative", 0.0, 0.0, 0.0, 0.0),
        ("cooperative", 0.5, 2.0, 3.0, -0.25 - 0.4 - 0.09),
        ("cooperative", -0.5, -2.0, -3.0, -0.25 - 0.4 - 0.09),
        ("cooperative", 0.5 + 2 * math.pi, 0.0, 0.0, -0.25),  # wrapped angle
        ("cooperative", 3.0, 0.0, 0.0, -9.0),
        ("cooperative", 4.0, 0.0, 0.0, -((4.0 - 2 * math.pi) ** 2)),
        ("cooperative", math.pi, 1.0, 10.0, -(math.pi**2) - 0.1 - 1.0),
        # diff_goal_symmetric: -(|phi| - pi/4)^2 - 0.1 omega^2 - 0.1 u^2
        ("diff_goal_symmetric", Q, 0.0, 0.0, 0.0),
        ("diff_goal_symmetric", -Q, 0.0, 0.0, 0.0),
        ("diff_goal_symmetric", 0.0, 0.0, 0.0, -(Q**2)),
        ("diff_goal_symmetric", 1.0, 1.0, 2.0, -((1.0 - Q) ** 2) - 0.1 - 0.4),
        ("diff_goal_symmetric", -1.0, 1.0, 2.0, -((1.0 - Q) ** 2) - 0.1 - 0.4),
        ("diff_goal_symmetric", -Q - 2 * math.pi, 0.0, 0.0, 0.0),
        # diff_goal_positive: -(phi - pi/4)^2 - 0.1 omega^2 - 0.1 u^2
        ("diff_goal_positive", Q, 0.0, 0.0, 0.0),
        ("diff_goal_positive", -Q, 0.0, 0.0, -((2 * Q) ** 2)),
        ("diff_goal_positive", 0.0, -3.0, 1.0, -(Q**2) - 0.9 - 0.1),
        ("diff_goal_positive", math.pi, 0.0, 0.0, -((math.pi - Q) ** 2)),
    ],
)
def test_reward_values(name, phi, omega, u, expected):
    reward = REWARDS[name]
    assert reward(phi, omega, u) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    terms = reward.terms(phi, omega, u)
    assert set(terms) == {"angle", "speed", "control", "reward"}
    assert terms["angle"] + terms["speed"] + terms["control"] == pytest.approx(terms["reward"])
    assert terms["speed"] == pytest.approx(-0.1 * omega**2)
    assert terms["control"] == pytest.approx(-reward.control_weight * u**2)
    assert terms["angle"] <= 0 and terms["speed"] <= 0 and terms["control"] <= 0


def test_control_weights():
    assert REWARDS["cooperative"].control_weight == 0.01
    assert REWARDS["diff_goal_symmetric"].control_weight == 0.1
    assert REWARDS["diff_goal_positive"].control_weight == 0.1


def test_preferred_angles():
    assert REWARDS["cooperative"].preferred_angles == (0.0,)
    assert REWARDS["diff_goal_symmetric"].preferred_angles == (-Q, Q)
    assert REWARDS["diff_goal_positive"].preferred_angles == (Q,)


def test_symmetric_reward_is_even_and_positive_is_not():
    phi = np.linspace(-3, 3, 61)
    sym, pos = REWARDS["diff_goal_symmetric"], REWARDS["diff_goal_positive"]
    np.testing.assert_allclose(sym(phi, 0.0, 0.0), sym(-phi, 0.0, 0.0))
    assert pos(0.5, 0.0, 0.0) > pos(-0.5, 0.0, 0.0)


# ----- make_reward --------------------------------------------------------------------------


def test_make_reward_by_name_returns_the_registry_entry():
    assert make_reward("cooperative") is REWARDS["cooperative"]


def test_make_reward_overrides():
    gym_like = make_reward("cooperative", control_weight=0.001)
    assert gym_like.control_weight == 0.001
    assert gym_like(0.0, 0.0, 2.0) == pytest.approx(-0.004)
    # The registry itself is untouched.
    assert REWARDS["cooperative"].control_weight == 0.01
    assert REWARDS["cooperative"](0.0, 0.0, 2.0) == pytest.approx(-0.04)

    # Mapping spec, as from a config file; keyword overrides win over the mapping.
    r = make_reward({"name": "diff_goal_symmetric", "negative_side_weight": 0.7})
    assert r.name == "diff_goal_symmetric" and r.negative_side_weight == 0.7
    # The negative side's angle term is scaled by 0.7, the positive side's is not.
    assert r(-1.0, 0.0, 0.0) == pytest.approx(-0.7 * (1.0 - Q) ** 2)
    assert r(1.0, 0.0, 0.0) == pytest.approx(-((1.0 - Q) ** 2))
    assert r(-1.0, 1.0, 1.0) == pytest.approx(-0.7 * (1.0 - Q) ** 2 - 0.1 - 0.1)
    r2 = make_reward({"name": "cooperative", "control_weight": 0.5}, control_weight=0.2)
    assert r2.control_weight == 0.2

    # Instance spec with overrides.
    r3 = make_reward(REWARDS["diff_goal_positive"], target=0.3, speed_weight=0.0)
    assert r3(0.3, 5.0, 0.0) == pytest.approx(0.0, abs=1e-15)
    assert r3.name == "diff_goal_positive"
    assert make_reward(r3) is r3


def test_make_reward_unknown_name():
    with pytest.raises(ValueError, match=r"unknown reward 'nope'; allowed: \['cooperative'"):
        make_reward("nope")
    with pytest.raises(ValueError, match="unknown reward None"):
        make_reward({"control_weight": 0.1})


def test_make_reward_unknown_option():
    with pytest.raises(ValueError, match=r"unknown reward option\(s\) \['foo'\]; allowed: "):
        make_reward("cooperative", foo=1.0)
    with pytest.raises(ValueError, match=r"unknown reward option\(s\) \['bar', 'name2'\]"):
        make_reward({"name": "cooperative", "bar": 1, "name2": "x"})


# ----- torch == numpy -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "reward",
    [
        *REWARDS.values(),
        make_reward("diff_goal_symmetric", negative_side_weight=0.7),
        make_reward("cooperative", control_weight=0.001),
    ],
    ids=lambda r: f"{r.name}-{r.negative_side_weight}-{r.control_weight}",
)
def test_torch_and_numpy_agree(reward):
    rng = np.random.default_rng(0)
    phi = rng.uniform(-10, 10, (8, 64))
    omega = rng.uniform(-10, 10, (8, 64))
    u = rng.uniform(-5, 5, (8, 64))
    r_np = reward(phi, omega, u)
    r_t = reward(torch.from_numpy(phi), torch.from_numpy(omega), torch.from_numpy(u))
    assert isinstance(r_t, torch.Tensor) and r_t.dtype == torch.float64
    assert r_np.shape == r_t.shape == (8, 64)
    np.testing.assert_allclose(r_t.numpy(), r_np, rtol=1e-12, atol=1e-12)
    # Elementwise equals the scalar (float) path.
    for i, j in [(0, 0), (3, 17), (7, 63)]:
        assert float(r_np[i, j]) == pytest.approx(
            reward(float(phi[i, j]), float(omega[i, j]), float(u[i, j])), rel=1e-12
        )


# ----- the env pays these rewards -----------------------------------------------------------


def test_env_rewards_use_pre_step_state_and_applied_control():
    env = shared_pendulum_v0.parallel_env(
        n_agents=2, rewards=["diff_goal_symmetric", "diff_goal_positive"], control_limit=[2.0, 5.0]
    )
    env.reset(options={"state": (-1.0, 0.5)})
    _, rewards, _, _, infos = env.step({"agent_0": 3.0, "agent_1": -1.0})  # agent_0 clipped to 2
    assert rewards["agent_0"] == pytest.approx(-((1.0 - Q) ** 2) - 0.1 * 0.25 - 0.1 * 4.0)
    assert rewards["agent_1"] == pytest.approx(-((-1.0 - Q) ** 2) - 0.1 * 0.25 - 0.1 * 1.0)
    assert infos["agent_0"]["reward_control"] == pytest.approx(-0.4)
    assert infos["agent_1"]["reward_angle"] == pytest.approx(-((1.0 + Q) ** 2))


def test_env_accepts_one_reward_spec_for_all_agents():
    spec = {"name": "cooperative", "control_weight": 0.001}
    for n in (1, 2, 3):
        env = shared_pendulum_v0.parallel_env(n_agents=n, rewards=spec)
        assert [r.control_weight for r in env.rewards] == [0.001] * n
        env = shared_pendulum_v0.parallel_env(n_agents=n, rewards=REWARDS["diff_goal_positive"])
        assert [r.name for r in env.rewards] == ["diff_goal_positive"] * n
        env = shared_pendulum_v0.parallel_env(n_agents=n, rewards="diff_goal_symmetric")
        assert [r.name for r in env.rewards] == ["diff_goal_symmetric"] * n
    env = shared_pendulum_v0.parallel_env(n_agents=2, rewards=[spec, "diff_goal_positive"])
    assert [r.name for r in env.rewards] == ["cooperative", "diff_goal_positive"]
    assert env.rewards[0].control_weight == 0.001
