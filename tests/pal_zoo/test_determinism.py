"""Seeded runs are reproducible; different seeds give different runs."""

from __future__ import annotations

import numpy as np
import pytest

from pal_zoo import shared_pendulum_v0

N_STEPS = 500

CONFIGS = [
    dict(n_agents=2),
    dict(n_agents=3, dynamics="gym", observe_partner_action=True),
    dict(
        n_agents=2,
        control_limit=[2.0, 6.0],
        rewards=["diff_goal_symmetric", "diff_goal_positive"],
        observe_partner_action=True,
    ),
]


def rollout(cfg: dict, seed: int, env=None):
    """Reset with ``seed``, seed every action space from it and take random actions."""
    env = env or shared_pendulum_v0.parallel_env(**cfg)
    obs, infos = env.reset(seed=seed)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(seed + 1000 * i)
    traj = {"obs": [obs], "rewards": [], "infos": [infos], "actions": []}
    for _ in range(N_STEPS):
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        traj["actions"].append(actions)
        traj["obs"].append(obs)
        traj["rewards"].append(rewards)
        traj["infos"].append(infos)
        assert not any(terms.values()) and not any(truncs.values())
    traj["final_state"] = env.physical_state
    return traj


def assert_same(t1, t2):
    assert len(t1["obs"]) == len(t2["obs"]) == N_STEPS + 1
    for o1, o2 in zip(t1["obs"], t2["obs"]):
        assert o1.keys() == o2.keys()
        for a in o1:
            np.testing.assert_array_equal(o1[a], o2[a])
    for r1, r2 in zip(t1["rewards"], t2["rewards"]):
        assert r1 == r2
    for i1, i2 in zip(t1["infos"], t2["infos"]):
        assert i1.keys() == i2.keys()
        for a in i1:
            assert i1[a].keys() == i2[a].keys()
            for k in i1[a]:
                np.testing.assert_array_equal(i1[a][k], i2[a][k])
    for a1, a2 in zip(t1["actions"], t2["actions"]):
        for a in a1:
            np.testing.assert_array_equal(a1[a], a2[a])
    np.testing.assert_array_equal(t1["final_state"], t2["final_state"])


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_same_seed_same_trajectory(cfg):
    t1 = rollout(cfg, seed=123)
    t2 = rollout(cfg, seed=123)
    assert_same(t1, t2)
    # Re-seeding an env that has already run reproduces the run too.
    env = shared_pendulum_v0.parallel_env(**cfg)
    rollout(cfg, seed=7, env=env)
    assert_same(t1, rollout(cfg, seed=123, env=env))
    # Sanity: the run actually moved and got non-trivial rewards.
    assert np.ptp([o["agent_0"][0] for o in t1["obs"]]) > 0.5
    assert len({r["agent_0"] for r in t1["rewards"]}) > N_STEPS // 2


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_different_seeds_differ(cfg):
    t1 = rollout(cfg, seed=123)
    t2 = rollout(cfg, seed=124)
    assert not np.array_equal(t1["obs"][0]["agent_0"], t2["obs"][0]["agent_0"])
    steps_differing = sum(
        not np.array_equal(o1["agent_0"], o2["agent_0"]) for o1, o2 in zip(t1["obs"], t2["obs"])
    )
    assert steps_differing > 0.9 * N_STEPS
    assert [r["agent_0"] for r in t1["rewards"]] != [r["agent_0"] for r in t2["rewards"]]


def test_reset_without_seed_continues_the_stream():
    env = shared_pendulum_v0.parallel_env(n_agents=2)
    first, _ = env.reset(seed=5)
    second, _ = env.reset()
    assert not np.array_equal(first["agent_0"], second["agent_0"])
    again, _ = env.reset(seed=5)
    np.testing.assert_array_equal(first["agent_0"], again["agent_0"])
