"""PettingZoo (parallel and AEC) and TorchRL API conformance, spaces and observation layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test

from pal_zoo import shared_pendulum_v0

# The paper preset has an unbounded speed by design, and per-agent limits give agents
# different observation bounds; PettingZoo's checker warns about both.
pytestmark = [
    pytest.mark.filterwarnings("ignore:Agent's m..imum observation space value:UserWarning"),
    pytest.mark.filterwarnings("ignore:Agents have different observation space:UserWarning"),
]

CONFIGS = [
    dict(n_agents=1),
    dict(n_agents=2),
    dict(n_agents=3),
    dict(n_agents=1, dynamics="gym", max_cycles=50),
    dict(n_agents=2, dynamics="gym"),
    dict(n_agents=3, dynamics="gym", observe_partner_action=True, max_cycles=50),
    dict(n_agents=1, observe_partner_action=True),
    dict(n_agents=2, observe_partner_action=True, max_cycles=50),
    dict(n_agents=3, control_limit=[1.0, 2.5, 5.0], observe_partner_action=True),
    dict(n_agents=2, control_limit=[2.0, 8.0], dynamics="gym", max_cycles=50),
    dict(n_agents=2, rewards=["diff_goal_symmetric", "diff_goal_positive"]),
    dict(
        n_agents=2,
        rewards=["diff_goal_symmetric", "diff_goal_positive"],
        observe_partner_action=True,
        max_cycles=50,
    ),
]


def _id(cfg: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in cfg.items())


@pytest.mark.parametrize("cfg", CONFIGS, ids=_id)
def test_parallel_api(cfg):
    parallel_api_test(shared_pendulum_v0.parallel_env(**cfg), num_cycles=200)


@pytest.mark.parametrize("cfg", CONFIGS, ids=_id)
def test_aec_api(cfg):
    api_test(shared_pendulum_v0.env(**cfg), num_cycles=200)


@pytest.mark.parametrize(
    "cfg",
    [
        dict(n_agents=2, observe_partner_action=True, max_cycles=50),
        dict(
            n_agents=3,
            dynamics="gym",
            control_limit=[1.0, 2.0, 3.0],
            rewards=["diff_goal_symmetric", "diff_goal_positive", "cooperative"],
        ),
    ],
    ids=_id,
)
def test_torchrl_wrapper_specs(cfg):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import MarlGroupMapType, check_env_specs

    par = shared_pendulum_v0.parallel_env(**cfg)
    env = PettingZooWrapper(env=par, group_map=MarlGroupMapType.ONE_GROUP_PER_AGENT, seed=0)
    check_env_specs(env)
    n = cfg["n_agents"]
    assert set(env.group_map) == {f"agent_{i}" for i in range(n)}
    obs_dim = 1 + n if cfg.get("observe_partner_action") else 2
    td = env.rollout(5)
    for i in range(n):
        a = f"agent_{i}"
        assert td[a, "observation"].shape == (5, 1, obs_dim)
        assert td["next", a, "reward"].shape == (5, 1, 1)
        assert td[a, "info", "applied_controls"].shape == (5, 1, n)
    env.close()


# ----- spaces ---------------------------------------------------------------------------


@pytest.mark.parametrize("observe", [False, True])
@pytest.mark.parametrize("dynamics", ["paper", "gym"])
def test_spaces_are_cached_and_bounded(dynamics, observe):
    limits = [1.0, 2.5, 5.0]
    env = shared_pendulum_v0.parallel_env(
        n_agents=3, dynamics=dynamics, control_limit=limits, observe_partner_action=observe
    )
    omega_bound = 8.0 if dynamics == "gym" else np.inf
    for i, a in enumerate(env.possible_agents):
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
        act = env.action_space(a)
        assert act.shape == (1,) and act.dtype == np.float32
        np.testing.assert_allclose(act.low, [-limits[i]])
        np.testing.assert_allclose(act.high, [limits[i]])
        obs = env.observation_space(a)
        assert obs.dtype == np.float32
        partner_limits = [lim for j, lim in enumerate(limits) if j != i] if observe else []
        high = np.array([np.pi, omega_bound, *partner_limits], dtype=np.float32)
        assert obs.shape == high.shape
        np.testing.assert_array_equal(obs.high, high)
        np.testing.assert_array_equal(obs.low, -high)
    # The spaces survive reset (same objects, not rebuilt).
    before = {a: (env.observation_space(a), env.action_space(a)) for a in env.possible_agents}
    env.reset(seed=1)
    for a in env.possible_agents:
        assert env.observation_space(a) is before[a][0]
        assert env.action_space(a) is before[a][1]
    aec = shared_pendulum_v0.env(n_agents=2)
    assert aec.observation_space("agent_0") is aec.observation_space("agent_0")
    assert aec.action_space("agent_1") is aec.action_space("agent_1")


# ----- observation layout ---------------------------------------------------------------


def test_observation_layout_with_partner_actions():
    env = shared_pendulum_v0.parallel_env(n_agents=3, observe_partner_action=True)
    phi0, omega0 = 4.0, 1.5  # phi0 is past pi: wrapped to 4 - 2 pi
    obs, infos = env.reset(options={"state": (phi0, omega0)})
    for a in env.agents:
        np.testing.assert_allclose(obs[a], [4.0 - 2 * math.pi, 1.5, 0.0, 0.0], rtol=1e-6)
        assert obs[a].dtype == np.float32
        np.testing.assert_array_equal(infos[a]["applied_controls"], [0.0, 0.0, 0.0])

    # agent_1's -7 is clipped to its limit 5.
    obs, *_ = env.step({"agent_0": 1.0, "agent_1": np.array([-7.0]), "agent_2": [2.5]})
    # Explicit Euler by hand (paper preset): gravity gain 1.5 g / l = 15, unit control gain.
    phi1 = phi0 + omega0 * 0.05
    omega1 = omega0 + (15.0 * math.sin(phi0) + (1.0 - 5.0 + 2.5)) * 0.05
    phi1_wrapped = phi1 - 2 * math.pi
    expected_partners = {"agent_0": [-5.0, 2.5], "agent_1": [1.0, 2.5], "agent_2": [1.0, -5.0]}
    for a, partners in expected_partners.items():
        np.testing.assert_allclose(obs[a], [phi1_wrapped, omega1, *partners], rtol=1e-6)

    # The next observation shows the newest applied controls, not the first ones.
    obs, *_ = env.step({"agent_0": 0.0, "agent_1": 0.5, "agent_2": -1.0})
    np.testing.assert_allclose(obs["agent_0"][2:], [0.5, -1.0])
    np.testing.assert_allclose(obs["agent_2"][2:], [0.0, 0.5])

    # reset clears the partners' previous controls.
    obs, _ = env.reset(options={"state": (0.1, 0.0)})
    for a in env.agents:
        np.testing.assert_array_equal(obs[a][2:], [0.0, 0.0])


def test_observation_without_partner_actions_is_state():
    env = shared_pendulum_v0.parallel_env(n_agents=2)
    obs, _ = env.reset(options={"state": (-4.0, -2.0)})
    for a in env.agents:
        np.testing.assert_allclose(obs[a], [-4.0 + 2 * math.pi, -2.0], rtol=1e-6)
    np.testing.assert_allclose(env.state(), [-4.0 + 2 * math.pi, -2.0], rtol=1e-6)
    np.testing.assert_array_equal(env.physical_state, [-4.0, -2.0])


@pytest.mark.parametrize(
    "phi, expected",
    [(math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi), (2 * math.pi, 0.0)],
)
def test_observed_phi_at_the_seam(phi, expected):
    env = shared_pendulum_v0.parallel_env(n_agents=1)
    obs, _ = env.reset(options={"state": (phi, 0.0)})
    assert obs["agent_0"][0] == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("dynamics", ["paper", "gym"])
def test_observed_phi_stays_wrapped_along_a_rollout(dynamics):
    env = shared_pendulum_v0.parallel_env(n_agents=2, dynamics=dynamics)
    obs, _ = env.reset(seed=3, options={"state": (2.5, 8.0)})
    for a in env.agents:
        env.action_space(a).seed(3)
    phis, raw = [], []
    for _ in range(300):
        obs, *_ = env.step({a: np.array([5.0], np.float32) for a in env.agents})
        phis.append(obs["agent_0"][0])
        raw.append(env.physical_state[0])
        assert env.observation_space("agent_0").contains(obs["agent_0"])
    phis, raw = np.array(phis), np.array(raw)
    # Full-force pushing spins the pendulum many times round ...
    assert np.ptp(raw) > 4 * math.pi
    # ... yet the observed angle stays in (-pi, pi] and equals the raw angle mod 2 pi.
    assert np.all(phis > -np.float32(math.pi)) and np.all(phis <= np.float32(math.pi))
    turns = (raw - phis) / (2 * math.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-5)


def test_infos_and_truncation():
    env = shared_pendulum_v0.parallel_env(n_agents=2, max_cycles=50)
    _, infos = env.reset(seed=0)
    reset_keys = {a: set(infos[a]) for a in env.agents}
    assert reset_keys["agent_0"] == {
        "applied_controls",
        "reward_angle",
        "reward_speed",
        "reward_control",
    }
    for t in range(50):
        assert env.agents == ["agent_0", "agent_1"]
        obs, rewards, terms, truncs, infos = env.step({"agent_0": 0.3, "agent_1": -0.2})
        for a in ["agent_0", "agent_1"]:
            assert set(infos[a]) == reset_keys[a]
            total = infos[a]["reward_angle"] + infos[a]["reward_speed"] + infos[a]["reward_control"]
            assert rewards[a] == pytest.approx(total, rel=1e-12, abs=1e-12)
            assert terms[a] is False
            assert truncs[a] is (t == 49)
    assert env.agents == []
    with pytest.raises(ValueError, match="finished run"):
        env.step({"agent_0": 0.0, "agent_1": 0.0})
    env.reset(seed=0)
    assert env.agents == ["agent_0", "agent_1"]


def test_continuing_run_never_ends():
    env = shared_pendulum_v0.parallel_env(n_agents=2)
    env.reset(seed=0)
    for _ in range(500):
        _, _, terms, truncs, _ = env.step({"agent_0": 0.0, "agent_1": 0.0})
        assert not any(terms.values()) and not any(truncs.values())
    assert env.agents == ["agent_0", "agent_1"]
