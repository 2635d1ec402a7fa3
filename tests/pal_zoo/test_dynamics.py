"""The dynamics presets: gym equivalence, paper equilibria, numpy/torch agreement, wrap_angle."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
import torch

from pal_zoo import shared_pendulum_v0
from pal_zoo.dynamics import PendulumDynamics, wrap_angle
from pal_zoo.rewards import make_reward

DT = 0.05
GYM_REWARD = {"name": "cooperative", "control_weight": 0.001}


def assert_same_state(ours, theirs, atol=1e-5):
    assert abs(wrap_angle(ours[0] - theirs[0])) <= atol, (ours, theirs)
    assert abs(ours[1] - theirs[1]) <= atol, (ours, theirs)


# ----- (a) the gym preset is gymnasium's Pendulum-v1 ----------------------------------------


@pytest.mark.parametrize("n_agents", [1, 2, 3])
@pytest.mark.parametrize("seed, x0", [(0, None), (1, None), (2, (0.3, 7.9))])
def test_gym_preset_matches_gymnasium_pendulum(n_agents, seed, x0):
    rng = np.random.default_rng(seed)
    gym_env = gymnasium.make("Pendulum-v1").unwrapped
    gym_env.reset(seed=seed)
    if x0 is None:
        x0 = (rng.uniform(-math.pi, math.pi), rng.uniform(-8, 8))
    x0 = np.array(x0, dtype=np.float64)
    gym_env.state = x0.copy()
    env = shared_pendulum_v0.parallel_env(
        n_agents=n_agents, dynamics="gym", rewards=[GYM_REWARD] * n_agents
    )
    obs, _ = env.reset(options={"state": x0})
    assert_same_state(env.physical_state, gym_env.state, atol=0)

    speeds = []
    for t in range(250):
        # The fast start is pushed the way it spins, so gym's speed clip is exercised.
        u = 2.0 if (x0[1] > 7 and t < 20) else rng.uniform(-2.0, 2.0)
        gym_obs, gym_reward, *_ = gym_env.step(np.array([u]))
        actions = {a: np.zeros(1) for a in env.agents}
        actions["agent_0"] = np.array([u])
        obs, rewards, *_ = env.step(actions)

        assert_same_state(env.physical_state, gym_env.state)
        speeds.append(gym_env.state[1])
        # gym observes (cos, sin, omega) of the same state.
        phi, omega = obs["agent_0"][:2]
        np.testing.assert_allclose(
            [math.cos(phi), math.sin(phi), omega], gym_obs, rtol=1e-5, atol=1e-5
        )
        # Our cooperative reward with control weight 0.001 is gym's -cost ...
        assert rewards["agent_0"] == pytest.approx(gym_reward, abs=1e-6)
        # ... and the idle partners pay no control cost.
        for a in env.agents[1:]:
            assert rewards[a] == pytest.approx(gym_reward + 0.001 * u**2, abs=1e-6)
    if x0[1] > 7:
        assert max(speeds) == 8.0


def test_gym_preset_sums_the_agents_controls():
    """Two agents splitting gym's torque between them give gym's trajectory."""
    rng = np.random.default_rng(5)
    gym_env = gymnasium.make("Pendulum-v1").unwrapped
    gym_env.reset(seed=5)
    x0 = np.array([2.0, -3.0])
    gym_env.state = x0.copy()
    env = shared_pendulum_v0.parallel_env(n_agents=2, dynamics="gym")
    env.reset(options={"state": x0})
    for _ in range(200):
        u = rng.uniform(-2.0, 2.0)
        share = rng.uniform(0, 1)
        gym_env.step(np.array([u]))
        env.step({"agent_0": np.array([share * u]), "agent_1": np.array([(1 - share) * u])})
        assert_same_state(env.physical_state, gym_env.state)


def test_gym_reward_spec_is_gym_cost():
    r = make_reward("cooperative", control_weight=0.001)
    phi, omega, u = 2.5, -4.0, 1.7
    assert r(phi, omega, u) == pytest.approx(-(phi**2 + 0.1 * omega**2 + 0.001 * u**2))


def test_gym_preset_clips_speed_and_total_control():
    dyn = PendulumDynamics("gym", total_control_limit=10.0)
    # Total 12 is clipped to 10: gain 3 -> accel 30 at phi = 0.
    x = dyn.step(np.array([0.0, 0.0]), np.array([6.0, 6.0]))
    np.testing.assert_allclose(x, [30 * DT * DT, 30 * DT])
    x = dyn.step(np.array([0.0, 7.9]), np.array([10.0]))
    np.testing.assert_allclose(x, [8.0 * DT, 8.0])


# ----- (b) the paper preset's equilibria ----------------------------------------------------


def _run(dyn, x0, controls, n):
    xs = [np.asarray(x0, dtype=np.float64)]
    for _ in range(n):
        xs.append(dyn.step(xs[-1], np.asarray(controls, dtype=np.float64)))
    return np.array(xs)


def test_paper_upright_is_an_unstable_equilibrium():
    dyn = PendulumDynamics("paper")
    xs = _run(dyn, (0.0, 0.0), [0.0, 0.0], 200)
    np.testing.assert_array_equal(xs, 0.0)  # exactly at rest
    for eps in (1e-6, -1e-6):
        xs = _run(dyn, (eps, 0.0), [0.0, 0.0], 200)
        dev = np.abs(wrap_angle(xs[:, 0]))
        # Linearised growth factor per step is 1 + sqrt(15) dt ~ 1.19: 1e-6 -> 0.5 in ~75 steps.
        assert dev[30] > 100 * abs(eps)
        assert dev.max() > 0.5
        # It falls the way it was pushed.
        assert np.sign(xs[30, 0]) == np.sign(eps)


@pytest.mark.parametrize("eps", [1e-3, -1e-3])
def test_paper_hanging_is_a_stable_equilibrium(eps):
    dyn = PendulumDynamics("paper")
    xs = _run(dyn, (math.pi, 0.0), [0.0, 0.0], 200)
    assert np.abs(wrap_angle(xs[:, 0] - math.pi)).max() < 1e-12
    assert np.abs(xs[:, 1]).max() < 1e-12

    xs = _run(dyn, (math.pi + eps, 0.0), [0.0, 0.0], 200)
    dev = wrap_angle(xs[:, 0] - math.pi)
    # Explicit Euler on the linearised oscillator (w^2 = 15) multiplies the amplitude by
    # sqrt(1 + w^2 dt^2) per step: ~40x over 200 steps. It must grow no faster than that ...
    bound = abs(eps) * (1 + 15 * DT**2) ** (200 / 2) * 1.1
    assert np.abs(dev).max() < bound
    assert np.abs(dev).max() < 0.05
    # ... and it oscillates about the bottom (crosses it) rather than falling away.
    assert (np.diff(np.sign(dev)) != 0).sum() >= 4
    # Contrast: the same perturbation at the top leaves the neighbourhood within 50 steps.
    up = _run(dyn, (eps, 0.0), [0.0, 0.0], 50)
    assert np.abs(wrap_angle(up[:, 0])).max() > 0.5


def test_gym_hanging_is_stable_without_energy_gain():
    dyn = PendulumDynamics("gym")
    xs = _run(dyn, (math.pi + 1e-3, 0.0), [0.0], 200)
    assert np.abs(wrap_angle(xs[:, 0] - math.pi)).max() < 1.1e-3


def test_paper_max_control_cannot_hold_horizontal():
    dyn = PendulumDynamics("paper")
    # Holding at pi/2 needs a total control of -15; the agents have at most 2 x 5 = 10.
    assert dyn.holding_control(math.pi / 2) == pytest.approx(-15.0)
    x1 = dyn.step(np.array([math.pi / 2, 0.0]), np.array([-5.0, -5.0]))
    accel = (x1[1] - 0.0) / DT
    assert accel == pytest.approx(15.0 - 10.0)

    env = shared_pendulum_v0.parallel_env(n_agents=2)
    env.reset(options={"state": (math.pi / 2, 0.0)})
    phis = []
    for _ in range(40):
        # Asking for more than the limit is clipped to -5 each.
        _, _, _, _, infos = env.step({"agent_0": -100.0, "agent_1": -5.0})
        np.testing.assert_array_equal(infos["agent_0"]["applied_controls"], [-5.0, -5.0])
        phis.append(env.physical_state[0])
    phis = np.array(phis)
    # It falls away from horizontal, past pi - asin(2/3) where gravity and the full control
    # balance, towards hanging (then swings about that balance angle).
    assert np.all(np.diff(phis[:20]) > 0)
    assert phis[19] > math.pi - math.asin(2 / 3) + 0.5


# ----- (c) numpy and torch paths agree ------------------------------------------------------


@pytest.mark.parametrize("preset", ["paper", "gym"])
@pytest.mark.parametrize("n_agents", [1, 2, 3])
def test_numpy_and_torch_step_agree(preset, n_agents):
    dyn = PendulumDynamics(preset)
    rng = np.random.default_rng(n_agents)
    state = np.stack([rng.uniform(-7, 7, 256), rng.uniform(-12, 12, 256)], axis=-1)
    controls = rng.uniform(-8, 8, (256, n_agents))  # totals beyond 10, speeds beyond 8
    out_np = dyn.step(state, controls)
    out_t = dyn.step(torch.from_numpy(state), torch.from_numpy(controls))
    assert isinstance(out_np, np.ndarray) and isinstance(out_t, torch.Tensor)
    assert out_np.shape == out_t.shape == (256, 2)
    assert out_t.dtype == torch.float64
    np.testing.assert_allclose(out_t.numpy(), out_np, rtol=1e-12, atol=1e-12)
    if preset == "gym":
        assert np.abs(out_np[:, 1]).max() == 8.0  # the speed clip was exercised
    # Batched torch equals row by row (tensor rows and numpy rows).
    for i in range(0, 256, 17):
        row_t = dyn.step(torch.from_numpy(state[i]), torch.from_numpy(controls[i]))
        torch.testing.assert_close(out_t[i], row_t, rtol=0, atol=0)
        np.testing.assert_allclose(dyn.step(state[i], controls[i]), out_np[i], rtol=0, atol=0)
    # Arbitrary batch shapes.
    s = torch.from_numpy(state).reshape(16, 16, 2)
    c = torch.from_numpy(controls).reshape(16, 16, n_agents)
    torch.testing.assert_close(dyn.step(s, c).reshape(256, 2), out_t, rtol=0, atol=0)


@pytest.mark.parametrize("preset", ["paper", "gym"])
def test_env_uses_the_dynamics(preset):
    dyn = PendulumDynamics(preset)
    env = shared_pendulum_v0.parallel_env(n_agents=2, dynamics=preset)
    rng = np.random.default_rng(0)
    env.reset(options={"state": (1.0, 2.0)})
    x = np.array([1.0, 2.0])
    for _ in range(100):
        u = rng.uniform(-5, 5, 2)
        env.step({"agent_0": u[:1], "agent_1": u[1:]})
        x = dyn.step(x, u)
        np.testing.assert_array_equal(env.physical_state, x)


# ----- (d) wrap_angle -----------------------------------------------------------------------


def test_wrap_angle_points():
    pi = math.pi
    assert wrap_angle(pi) == pi
    assert wrap_angle(-pi) == pi
    assert wrap_angle(3 * pi) == pytest.approx(pi)
    assert wrap_angle(-3 * pi) == pytest.approx(pi)
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(2 * pi) == pytest.approx(0.0, abs=1e-12)
    assert wrap_angle(pi / 2 + 4 * pi) == pytest.approx(pi / 2)
    assert wrap_angle(-pi / 2 - 4 * pi) == pytest.approx(-pi / 2)
    assert wrap_angle(-pi + 1e-9) == pytest.approx(-pi + 1e-9)


def test_wrap_angle_range_and_congruence():
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            rng.uniform(-100, 100, 10_000),
            # Odd multiples of pi and their float neighbours: the seam.
            (2 * np.arange(-30, 31) + 1) * math.pi,
            np.nextafter((2 * np.arange(-30, 31) + 1) * math.pi, np.inf),
            np.nextafter((2 * np.arange(-30, 31) + 1) * math.pi, -np.inf),
        ]
    )
    for arr in (x, torch.from_numpy(x)):
        w = np.asarray(wrap_angle(arr))
        assert np.all(w > -math.pi) and np.all(w <= math.pi)
        turns = (x - w) / (2 * math.pi)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    # Odd multiples of pi land next to the seam, on either side (k * pi is rounded).
    seam = np.abs(wrap_angle((2 * np.arange(-30, 31) + 1) * math.pi))
    np.testing.assert_allclose(seam, math.pi, atol=1e-12)
    # A hair above pi wraps to pi, not to -pi.
    assert wrap_angle(np.nextafter(math.pi, 4.0)) == math.pi
    w32 = wrap_angle(torch.tensor([math.pi, -math.pi, 3 * math.pi], dtype=torch.float32))
    assert w32.dtype == torch.float32
    assert torch.all(w32 > 0)
