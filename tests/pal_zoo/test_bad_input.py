"""Bad actions and bad constructor arguments raise ValueError saying who and what; clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pal_zoo import shared_pendulum_v0


@pytest.fixture
def env():
    e = shared_pendulum_v0.parallel_env(n_agents=2, observe_partner_action=True)
    e.reset(options={"state": (0.4, -1.0)})
    e.step({"agent_0": 1.0, "agent_1": 2.0})
    return e


@pytest.mark.parametrize(
    "actions, message",
    [
        (
            {"agent_0": np.array([np.nan]), "agent_1": [0.0]},
            r"action of agent_0 is not finite: nan",
        ),
        ({"agent_0": [0.0], "agent_1": float("nan")}, r"action of agent_1 is not finite: nan"),
        (
            {"agent_0": [0.0], "agent_1": np.array([np.inf])},
            r"action of agent_1 is not finite: inf",
        ),
        ({"agent_0": -math.inf, "agent_1": 0.0}, r"action of agent_0 is not finite: -inf"),
        (
            {"agent_0": np.zeros(2), "agent_1": [0.0]},
            r"action of agent_0 must have shape \(1,\), got shape \(2,\)",
        ),
        (
            {"agent_0": [0.0], "agent_1": np.zeros((1, 1))},
            r"action of agent_1 must have shape \(1,\), got shape \(1, 1\)",
        ),
        (
            {"agent_0": [], "agent_1": [0.0]},
            r"action of agent_0 must have shape \(1,\), got shape \(0,\)",
        ),
        (
            {"agent_0": [0.0], "agent_1": [0.0], "agent_7": [0.0]},
            r"unknown agent\(s\) \['agent_7'\] in actions",
        ),
        ({"agent_0": [0.0], "bob": [0.0]}, r"unknown agent\(s\) \['bob'\]"),
        ({"agent_0": [0.0]}, r"missing action\(s\) for agent\(s\) \['agent_1'\]"),
        ({}, r"missing action\(s\) for agent\(s\) \['agent_0', 'agent_1'\]"),
        ({"agent_0": "abc", "agent_1": [0.0]}, r"action of agent_0 is not numeric: 'abc'"),
        ({"agent_0": [0.0], "agent_1": {"u": 1.0}}, r"action of agent_1 is not numeric"),
        ({"agent_0": [0.0], "agent_1": object()}, r"action of agent_1 is not numeric"),
    ],
    ids=[
        "nan-array",
        "nan-float",
        "inf",
        "-inf",
        "shape-2",
        "shape-1x1",
        "shape-0",
        "unknown-agent",
        "unknown-name",
        "missing-agent",
        "empty-dict",
        "string",
        "dict-action",
        "object",
    ],
)
def test_bad_actions_raise_and_leave_the_env_untouched(env, actions, message):
    before = env.physical_state
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    np.testing.assert_array_equal(env.physical_state, before)
    # The run goes on normally after the rejected step.
    obs, *_ = env.step({"agent_0": 0.0, "agent_1": 0.0})
    np.testing.assert_array_equal(obs["agent_0"][2:], [0.0])


@pytest.mark.parametrize("actions", [[0.0, 0.0], (0.0, 0.0), np.zeros(2), None, 1.0])
def test_non_dict_actions(env, actions):
    with pytest.raises(ValueError, match=r"actions must be a dict of agent -> action, got "):
        env.step(actions)


def test_non_dict_names_the_type(env):
    with pytest.raises(ValueError, match=r"got list$"):
        env.step([0.0, 0.0])


def test_scalar_and_shape_one_actions_are_accepted(env):
    _, _, _, _, infos = env.step({"agent_0": 0.5, "agent_1": np.array([-0.5], np.float32)})
    np.testing.assert_allclose(infos["agent_0"]["applied_controls"], [0.5, -0.5])
    _, _, _, _, infos = env.step({"agent_0": np.float64(1.5), "agent_1": np.array(2.0)})
    np.testing.assert_allclose(infos["agent_1"]["applied_controls"], [1.5, 2.0])


def test_out_of_range_actions_are_clipped():
    env = shared_pendulum_v0.parallel_env(
        n_agents=3, control_limit=[2.0, 5.0, 0.5], observe_partner_action=True
    )
    env.reset(options={"state": (0.0, 0.0)})
    obs, rewards, _, _, infos = env.step({"agent_0": 10.0, "agent_1": [-7.0], "agent_2": 0.25})
    for a in env.agents:
        np.testing.assert_array_equal(infos[a]["applied_controls"], [2.0, -5.0, 0.25])
    # The clipped controls are what the partners observe, the dynamics use and rewards charge.
    np.testing.assert_array_equal(obs["agent_0"][2:], np.float32([-5.0, 0.25]))
    np.testing.assert_array_equal(obs["agent_2"][2:], np.float32([2.0, -5.0]))
    assert env.physical_state[1] == pytest.approx((2.0 - 5.0 + 0.25) * 0.05)
    assert infos["agent_0"]["reward_control"] == pytest.approx(-0.01 * 4.0)
    assert infos["agent_1"]["reward_control"] == pytest.approx(-0.01 * 25.0)
    assert rewards["agent_2"] == pytest.approx(-0.01 * 0.0625)
    _, _, _, _, infos = env.step({"agent_0": -1e9, "agent_1": 1e9, "agent_2": -0.5})
    np.testing.assert_array_equal(infos["agent_2"]["applied_controls"], [-2.0, 5.0, -0.5])


def test_aec_env_clips_out_of_range_actions():
    aec = shared_pendulum_v0.env(n_agents=2, control_limit=1.0)
    aec.reset(seed=0)
    aec.step(np.array([3.0], np.float32))  # agent_0, clipped by PettingZoo's wrapper
    aec.step(np.array([-0.5], np.float32))  # agent_1: the parallel step runs now
    _, _, _, _, info = aec.last()
    np.testing.assert_allclose(info["applied_controls"], [1.0, -0.5])


def test_step_after_the_run_ended():
    env = shared_pendulum_v0.parallel_env(n_agents=1, max_cycles=1)
    env.reset(seed=0)
    env.step({"agent_0": 0.0})
    with pytest.raises(ValueError, match=r"finished run; call reset\(\) first"):
        env.step({"agent_0": 0.0})


BAD_ARGS = [
    (dict(n_agents=0), r"n_agents must be an integer >= 1, got 0"),
    (dict(n_agents=-2), r"n_agents must be an integer >= 1, got -2"),
    (dict(n_agents=1.5), r"n_agents must be an integer >= 1, got 1\.5"),
    (dict(n_agents="2"), r"n_agents must be an integer >= 1, got '2'"),
    (dict(dynamics="mujoco"), r"dynamics preset must be one of \('paper', 'gym'\), got 'mujoco'"),
    (
        dict(n_agents=2, rewards=["cooperative"]),
        r"rewards needs one name per agent \(2\), got \['cooperative'\]",
    ),
    (
        dict(n_agents=1, rewards=["cooperative", "cooperative"]),
        r"rewards needs one name per agent \(1\)",
    ),
    (dict(rewards="nope"), r"unknown reward 'nope'; allowed: "),
    (dict(rewards=["cooperative", "typo"]), r"unknown reward 'typo'"),
    (
        dict(rewards={"name": "cooperative", "wieght": 1}),
        r"unknown reward option\(s\) \['wieght'\]",
    ),
    (dict(control_limit=-1.0), r"control_limit must be positive finite numbers, got -1\.0"),
    (dict(control_limit=0.0), r"control_limit must be positive finite numbers"),
    (dict(control_limit=math.inf), r"control_limit must be positive finite numbers"),
    (dict(n_agents=2, control_limit=[1.0, -1.0]), r"control_limit must be positive finite"),
    (
        dict(n_agents=2, control_limit=[1.0, 2.0, 3.0]),
        r"control_limit needs one value per agent \(2\), got 3",
    ),
    (dict(render_mode="human"), r"render_mode must be None or one of \['rgb_array'\], got 'human'"),
    (dict(max_cycles=0), r"max_cycles must be None or an integer >= 1, got 0"),
    (dict(max_cycles=10.5), r"max_cycles must be None or an integer >= 1"),
    (dict(dt=-0.05), r"dynamics dt must be a positive finite number, got -0\.05"),
    (dict(total_control_limit=0.0), r"dynamics total_control_limit must be a positive"),
    (dict(g=math.nan), r"dynamics g must be a positive finite number"),
]


@pytest.mark.parametrize(
    "kwargs, message",
    BAD_ARGS,
    ids=[",".join(f"{k}={v!r}" for k, v in kw.items()) for kw, _ in BAD_ARGS],
)
def test_bad_constructor_args(kwargs, message):
    with pytest.raises(ValueError, match=message):
        shared_pendulum_v0.parallel_env(**kwargs)
    with pytest.raises(ValueError, match=message):
        shared_pendulum_v0.env(**kwargs)


@pytest.mark.parametrize(
    "state", [(0.0,), (0.0, 1.0, 2.0), (math.nan, 0.0), (0.0, math.inf), [[0.0, 0.0]]]
)
def test_bad_reset_state(state):
    env = shared_pendulum_v0.parallel_env(n_agents=1)
    with pytest.raises(ValueError, match=r"options\['state'\] must be finite \(phi, omega\)"):
        env.reset(options={"state": state})


def test_unknown_agent_in_space_lookup():
    env = shared_pendulum_v0.parallel_env(n_agents=2)
    with pytest.raises(
        ValueError, match=r"unknown agent 'agent_2'; agents are \['agent_0', 'agent_1'\]"
    ):
        env.action_space("agent_2")
    with pytest.raises(ValueError, match=r"unknown agent 'x'"):
        env.observation_space("x")
