"""Run outputs (experiments.outputs) and the reality loop (experiments.reality)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from PIL import Image

from agents.controllers import Controller, RealStep, ScriptedController
from agents.scripted import ScriptedParams
from experiments import outputs
from experiments.reality import RealityLoop, Trajectory
from pal_zoo import shared_pendulum_v0
from pal_zoo.dynamics import wrap_angle
from pal_zoo.rewards import make_reward

DT = 0.05


# ----- interval_row --------------------------------------------------------------------------
def _loop_arrays(n_steps: int = 60):
    """Arrays shaped like RealityLoop's: states [T + 1], controls and rewards [T, 2]."""
    k = np.arange(n_steps + 1)
    phi = np.full(n_steps + 1, 2.0)
    phi[[0, 1, 2, 38, 39, 40]] = 0.1  # within 0.2 rad of upright on these states only
    omega = 0.01 * k
    controls = np.stack([np.arange(n_steps) * 0.1, -np.ones(n_steps)], axis=1)
    rewards = np.stack([-np.arange(n_steps, dtype=float), np.full(n_steps, -2.0)], axis=1)
    return phi, controls, rewards, omega


def test_interval_row_values():
    phi, controls, rewards, omega = _loop_arrays()
    agents = ["agent_0", "agent_1"]
    row = outputs.interval_row(phi, controls, rewards, omega, agents, 20, 40, DT, 0.0, 0.2)
    assert row["time_s"] == pytest.approx(2.0)
    assert row["phi"] == phi[40] and row["omega"] == pytest.approx(0.40)
    assert row["u_agent_0"] == pytest.approx(np.mean(np.arange(20, 40) * 0.1))
    assert row["u_agent_1"] == pytest.approx(-1.0)
    # steps 20..39 over one second
    assert row["reward_agent_0"] == pytest.approx(-sum(range(20, 40)))
    assert row["reward_agent_1"] == pytest.approx(-40.0)
    assert row["reward_mean"] == pytest.approx((-sum(range(20, 40)) - 40.0) / 2)
    assert row["reward_team"] == pytest.approx(-sum(range(20, 40)) - 40.0)
    # the states after steps 20..39 are 21..40: 38, 39 and 40 are upright
    assert row["upright"] == pytest.approx(3 / 20)
    assert set(row) == {
        "time_s",
        "phi",
        "omega",
        "u_agent_0",
        "u_agent_1",
        "reward_agent_0",
        "reward_agent_1",
        "reward_mean",
        "reward_team",
        "upright",
    }


def test_interval_row_target_and_tolerance():
    phi, controls, rewards, omega = _loop_arrays()
    agents = ["a", "b"]
    row = outputs.interval_row(phi, controls, rewards, omega, agents, 0, 20, DT, 2.0, 0.2)
    # states 1..20, all at 2.0 rad except 1 and 2
    assert row["upright"] == pytest.approx(18 / 20)
    row = outputs.interval_row(phi, controls, rewards, omega, agents, 0, 20, DT, 0.0, 3.0)
    assert row["upright"] == 1.0
    assert "u_a" in row and "reward_b" in row


def test_interval_rows_partition_the_run():
    """Rows over consecutive intervals average to the whole-run reward per second."""
    phi, controls, rewards, omega = _loop_arrays(60)
    agents = ["agent_0", "agent_1"]
    rows = [
        outputs.interval_row(phi, controls, rewards, omega, agents, k, k + 20, DT, 0.0, 0.2)
        for k in (0, 20, 40)
    ]
    whole = rewards.sum(axis=0) / (60 * DT)
    assert np.mean([r["reward_agent_0"] for r in rows]) == pytest.approx(whole[0])
    assert [r["time_s"] for r in rows] == pytest.approx([1.0, 2.0, 3.0])


# ----- MetricsCSV and write_json -------------------------------------------------------------
def test_metrics_csv_writes_nan_for_missing_keys(tmp_path):
    path = tmp_path / "metrics.csv"
    out = outputs.MetricsCSV(path, ["time_s", "loss", "rtf"])
    out.write({"time_s": 1.0, "loss": 0.5, "rtf": 2.0})
    out.write({"time_s": 2.0, "rtf": 3.0, "not_a_column": 9.0})
    # rows are flushed as the run goes: readable before close()
    assert len(path.read_text().splitlines()) == 3
    out.close()
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["time_s", "loss", "rtf"]
    assert float(rows[0]["loss"]) == 0.5
    assert math.isnan(float(rows[1]["loss"]))
    assert float(rows[1]["rtf"]) == 3.0
    assert "not_a_column" not in rows[1]


def test_write_json_turns_inf_and_nan_into_null(tmp_path):
    data = {
        "a": math.inf,
        "b": -math.inf,
        "c": math.nan,
        "d": 1.5,
        "nested": {"x": [1.0, math.nan, {"y": np.float32("inf")}], "t": (np.float64(2.0), None)},
        "np_nan": np.float64("nan"),
        "np_int": np.int64(7),
        "s": "text",
    }
    path = outputs.write_json(tmp_path / "out.json", data)
    text = path.read_text()

    def reject(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    loaded = json.loads(text, parse_constant=reject)
    assert loaded == {
        "a": None,
        "b": None,
        "c": None,
        "d": 1.5,
        "nested": {"x": [1.0, None, {"y": None}], "t": [2.0, None]},
        "np_nan": None,
        "np_int": 7,
        "s": "text",
    }


# ----- figure and GIF ------------------------------------------------------------------------
def _trajectory(n_steps: int = 60, n_agents: int = 2) -> Trajectory:
    t = np.arange(n_steps + 1) * DT
    phi = wrap_angle(math.pi + 2.0 * t)  # turns steadily, so every frame differs
    controls = np.stack([np.sin(t[:-1] + i) * 4 for i in range(n_agents)], axis=1)
    rewards = -np.ones((n_steps, n_agents))
    return Trajectory(
        DT, [f"agent_{i}" for i in range(n_agents)], phi, 2.0 + 0 * t, controls, rewards
    )


def test_plot_run_writes_a_png(tmp_path):
    path = outputs.plot_run(_trajectory(), tmp_path / "trajectory.png", "title", [5.0, 5.0])
    assert path == tmp_path / "trajectory.png"
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size[0] > 500 and im.size[1] > 300


def test_write_rollout_gif_writes_the_last_seconds(tmp_path):
    traj = _trajectory(60)  # 3 s
    path = outputs.write_rollout_gif(traj, tmp_path / "rollout.gif", 1.0, [5.0, 5.0], fps=10)
    assert path == tmp_path / "rollout.gif"
    with Image.open(path) as im:
        assert im.format == "GIF"
        # the last 1 s (states 40..60) at 10 fps of a 20 Hz run: every 2nd state, 11 frames
        assert im.n_frames == 11


def test_write_rollout_gif_zero_seconds_writes_nothing(tmp_path):
    assert outputs.write_rollout_gif(_trajectory(), tmp_path / "g.gif", 0.0, [5.0, 5.0]) is None
    assert not (tmp_path / "g.gif").exists()


def test_trajectory_save_round_trips(tmp_path):
    traj = _trajectory(10)
    traj.save(tmp_path / "trajectory.npz")
    with np.load(tmp_path / "trajectory.npz") as z:
        assert float(z["dt"]) == DT
        assert list(z["agents"]) == ["agent_0", "agent_1"]
        np.testing.assert_allclose(z["time_s"], np.arange(11) * DT)
        np.testing.assert_array_equal(z["phi"], traj.phi)
        np.testing.assert_array_equal(z["controls"], traj.controls)
        np.testing.assert_array_equal(z["rewards"], traj.rewards)


def test_run_summary_on_a_hand_made_trajectory():
    n = 200  # 10 s: hanging 4 s, then upright
    phi = np.where(np.arange(n + 1) < 80, math.pi, 0.05)
    rewards = np.stack([np.full(n, -1.0), np.full(n, -3.0)], axis=1)
    traj = Trajectory(DT, ["agent_0", "agent_1"], phi, np.zeros(n + 1), np.zeros((n, 2)), rewards)
    s = outputs.run_summary(traj, 5.0, 7, "pal", 0.0, 0.2, 1.0, 2.0)
    assert s["setup"] == "pal" and s["seed"] == 7
    assert s["duration_s"] == pytest.approx(10.0)
    assert s["first_swing_up_time_s"] == pytest.approx(4.0)
    assert s["reward_per_s_first_2s"]["per_agent"] == pytest.approx([-20.0, -60.0])
    assert s["reward_per_s_whole_run"]["mean"] == pytest.approx(-40.0)
    assert s["reward_per_s_whole_run"]["team"] == pytest.approx(-80.0)
    assert s["upright_fraction"] == pytest.approx(121 / 201)
    assert s["real_time_factor"] == pytest.approx(2.0)
    s300 = outputs.run_summary(traj, 5.0, 7, "pal", 0.0, 0.2, 1.0, 300.0)
    assert "reward_per_s_first_300s" in s300


# ----- the reality loop ----------------------------------------------------------------------
class Recorder(Controller):
    """A real controller with a fixed open-loop plan that records what it is shown."""

    kind = "recorder"

    def __init__(self, plan: np.ndarray):
        self.plan = np.asarray(plan, dtype=np.float64)
        self.observations: list[np.ndarray] = []
        self.steps: list[RealStep] = []

    def act(self, observation: np.ndarray) -> float:
        self.observations.append(np.array(observation))
        return float(self.plan[len(self.observations) - 1])

    def observe(self, step: RealStep) -> None:
        self.steps.append(step)

    def state_dict(self) -> dict:
        return {"n": len(self.steps)}

    def load_state_dict(self, state: dict) -> None:
        pass


def _env(n_agents: int, rewards: list[str], dynamics: str = "paper", observe: bool = False):
    return shared_pendulum_v0.parallel_env(
        n_agents=n_agents,
        dynamics=dynamics,
        rewards=rewards,
        control_limit=5.0,
        observe_partner_action=observe,
    )


@pytest.mark.parametrize("dynamics", ["paper", "gym"])
def test_reality_loop_with_scripted_controllers(dynamics):
    rewards = ["cooperative", "diff_goal_positive"]
    env = _env(2, rewards, dynamics)
    params = [ScriptedParams(law="tanh_feedback"), ScriptedParams(law="energy_pd")]
    controllers = {
        a: ScriptedController(DT, 5.0, env.dynamics, p) for a, p in zip(env.possible_agents, params)
    }
    calls = []
    loop = RealityLoop(env, controllers, n_steps=40)
    wall = loop.run(
        seed=3, on_interval=lambda lp, w: calls.append((lp.steps_done, w)), interval_steps=10
    )
    assert wall > 0
    assert [k for k, _ in calls] == [10, 20, 30, 40]
    assert all(w1 <= w2 <= wall for (_, w1), (_, w2) in zip(calls, calls[1:]))

    traj = loop.trajectory()
    assert traj.n_steps == 40
    assert traj.phi.shape == traj.omega.shape == (41,)
    assert traj.controls.shape == traj.rewards.shape == (40, 2)
    assert traj.agents == env.possible_agents
    np.testing.assert_allclose(traj.time_s, np.arange(41) * DT)
    assert np.all(np.abs(traj.phi) <= math.pi)
    assert np.all(np.abs(traj.controls) <= 5.0)
    assert np.any(traj.controls != 0)

    # rewards are the named rewards of the recorded state and each agent's own control
    for i, name in enumerate(rewards):
        expected = make_reward(name)(traj.phi[:-1], traj.omega[:-1], traj.controls[:, i])
        np.testing.assert_allclose(traj.rewards[:, i], expected, rtol=1e-9, atol=1e-9)
    # the states follow the dynamics under the recorded controls
    x = np.stack([traj.phi[:-1], traj.omega[:-1]], axis=1)
    nxt = env.dynamics.step(x, traj.controls)
    np.testing.assert_allclose(wrap_angle(nxt[:, 0]), traj.phi[1:], atol=1e-9)
    np.testing.assert_allclose(nxt[:, 1], traj.omega[1:], atol=1e-9)


def test_reality_loop_starts_from_the_seeded_reset():
    env = _env(2, ["cooperative"] * 2)
    ctrl = {
        a: ScriptedController(DT, 5.0, env.dynamics, ScriptedParams()) for a in env.possible_agents
    }
    loop = RealityLoop(env, ctrl, n_steps=5)
    loop.run(seed=11)
    reference = _env(2, ["cooperative"] * 2)
    obs, _ = reference.reset(seed=11)
    assert loop.trajectory().phi[0] == pytest.approx(float(obs["agent_0"][0]), abs=1e-6)
    assert loop.trajectory().omega[0] == pytest.approx(float(obs["agent_0"][1]), abs=1e-6)


def test_reality_loop_partial_trajectory():
    env = _env(2, ["cooperative"] * 2)
    ctrl = {
        a: ScriptedController(DT, 5.0, env.dynamics, ScriptedParams()) for a in env.possible_agents
    }
    loop = RealityLoop(env, ctrl, n_steps=30)
    seen = []

    def on_interval(lp, wall):
        t = lp.trajectory()
        seen.append((t.n_steps, len(t.phi), t.rewards.shape))

    loop.run(seed=0, on_interval=on_interval, interval_steps=10)
    assert seen == [(10, 11, (10, 2)), (20, 21, (20, 2)), (30, 31, (30, 2))]


def test_controllers_see_only_their_own_stream_and_the_partners_sum():
    n_agents, n_steps = 3, 25
    rewards = ["cooperative", "diff_goal_symmetric", "diff_goal_positive"]
    env = _env(n_agents, rewards, observe=True)
    k = np.arange(n_steps)
    plans = [3 * np.sin(0.3 * k), np.full(n_steps, -1.25), 2.0 * np.cos(0.7 * k) + 0.5]
    plans[1][5] = 9.0  # beyond the limit of 5: the partners see the clipped control
    recorders = {a: Recorder(p) for a, p in zip(env.possible_agents, plans)}
    loop = RealityLoop(env, recorders, n_steps)
    loop.run(seed=5)
    traj = loop.trajectory()
    assert traj.controls[5, 1] == 5.0

    for i, rec in enumerate(recorders.values()):
        assert len(rec.steps) == len(rec.observations) == n_steps
        others = [j for j in range(n_agents) if j != i]
        for s, (obs, step) in enumerate(zip(rec.observations, rec.steps)):
            # its own applied control and reward, and the sum of the others' applied controls
            assert step.action == pytest.approx(traj.controls[s, i])
            assert step.partner_action == pytest.approx(traj.controls[s, others].sum())
            assert step.reward == pytest.approx(traj.rewards[s, i])
            assert step.time_s == pytest.approx((s + 1) * DT)
            # its own observation: state, then the partners' previous controls
            np.testing.assert_array_equal(step.observation, obs)
            assert obs[0] == pytest.approx(traj.phi[s], abs=1e-5)
            assert obs[1] == pytest.approx(traj.omega[s], abs=1e-4)
            previous = traj.controls[s - 1, others] if s else np.zeros(n_agents - 1)
            np.testing.assert_allclose(obs[2:], previous, atol=1e-6)
            if s + 1 < n_steps:
                np.testing.assert_array_equal(step.next_observation, rec.observations[s + 1])
        # the applied control is the plan, clipped to the limit (float32 on the way in)
        np.testing.assert_allclose(traj.controls[:, i], np.clip(plans[i], -5, 5), atol=1e-6)
    # the partners' sums differ between agents: each one excludes itself
    p0 = [s.partner_action for s in recorders["agent_0"].steps]
    p1 = [s.partner_action for s in recorders["agent_1"].steps]
    assert not np.allclose(p0, p1)
