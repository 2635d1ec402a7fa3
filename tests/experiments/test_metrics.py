"""Unit tests of experiments.metrics (DESIGN section 4) on hand-made trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments import metrics
from pal_zoo.dynamics import PendulumDynamics
from pal_zoo.rewards import REWARDS

DT = 0.05  # 20 steps a second, as in the env


# ----- reward per second ---------------------------------------------------------------------
def _ramp_rewards(n_steps: int = 100) -> np.ndarray:
    """Agent 0 gets reward k at step k, agent 1 a constant -1."""
    k = np.arange(n_steps, dtype=np.float64)
    return np.stack([k, -np.ones(n_steps)], axis=1)


def test_reward_per_second_whole_run_per_agent():
    rewards = _ramp_rewards(100)  # 5 s
    rps = metrics.reward_per_second(rewards, DT)
    assert rps.shape == (2,)
    assert rps[0] == pytest.approx(sum(range(100)) / 5.0)
    assert rps[1] == pytest.approx(-100 / 5.0)  # -1 per step = -20 per second


def test_reward_per_second_window_start_and_end():
    rewards = _ramp_rewards(100)
    rps = metrics.reward_per_second(rewards, DT, start_s=1.0, end_s=2.0)  # steps 20..39
    assert rps[0] == pytest.approx(sum(range(20, 40)) / 1.0)
    assert rps[1] == pytest.approx(-20.0)
    # start only: steps 60..99 over 2 s
    rps = metrics.reward_per_second(rewards, DT, start_s=3.0)
    assert rps[0] == pytest.approx(sum(range(60, 100)) / 2.0)
    # an end beyond the run is clipped to the run: the window is then 5 s, not 300 s
    rps = metrics.reward_per_second(rewards, DT, 0.0, 300.0)
    assert rps[1] == pytest.approx(-20.0)


def test_reward_per_second_empty_window_is_nan():
    rps = metrics.reward_per_second(_ramp_rewards(10), DT, start_s=5.0, end_s=6.0)
    assert rps.shape == (2,)
    assert np.all(np.isnan(rps))


def test_reward_per_second_accepts_1d_input():
    rps = metrics.reward_per_second(np.full(40, -2.0), DT)  # one agent, 2 s, -2 per step
    assert rps.shape == (1,)
    assert rps[0] == pytest.approx(-40.0)


def test_reward_summary_per_agent_mean_and_team():
    rewards = np.stack([np.full(40, -1.0), np.full(40, -3.0), np.full(40, -5.0)], axis=1)
    s = metrics.reward_summary(rewards, DT)
    assert s["per_agent"] == pytest.approx([-20.0, -60.0, -100.0])
    assert s["mean"] == pytest.approx(-60.0)
    assert s["team"] == pytest.approx(-180.0)
    assert all(isinstance(v, float) for v in s["per_agent"])
    assert isinstance(s["mean"], float) and isinstance(s["team"], float)


def test_reward_summary_window():
    rewards = _ramp_rewards(100)
    s = metrics.reward_summary(rewards, DT, start_s=1.0, end_s=2.0)
    a0 = sum(range(20, 40))
    assert s["per_agent"] == pytest.approx([a0, -20.0])
    assert s["mean"] == pytest.approx((a0 - 20.0) / 2)
    assert s["team"] == pytest.approx(a0 - 20.0)


def test_reward_summary_1d():
    s = metrics.reward_summary(np.full(20, 0.5), DT)
    assert s["per_agent"] == pytest.approx([10.0])
    assert s["mean"] == pytest.approx(10.0) and s["team"] == pytest.approx(10.0)


# ----- within --------------------------------------------------------------------------------
def test_within_plain_and_wrapped():
    phi = np.array([0.0, 0.19, -0.19, 0.21, -0.21, 2 * math.pi - 0.1, -2 * math.pi + 0.1, math.pi])
    expected = [True, True, True, False, False, True, True, False]
    assert metrics.within(phi).tolist() == expected


def test_within_target_wraps_across_pi():
    phi = np.array([math.pi - 0.1, -math.pi + 0.1, 3 * math.pi, 0.0, math.pi - 0.3])
    assert metrics.within(phi, target=math.pi).tolist() == [True, True, True, False, False]
    # a target given as -pi is the same angle as +pi
    assert metrics.within(phi, target=-math.pi).tolist() == [True, True, True, False, False]


def test_within_custom_tolerance_and_target():
    phi = np.array([0.5, 0.75, 1.0, 1.1])
    assert metrics.within(phi, target=0.75, tolerance=0.3).tolist() == [True, True, True, False]


# ----- first swing-up time -------------------------------------------------------------------
def _hanging(seconds: float) -> np.ndarray:
    return np.full(round(seconds / DT), math.pi)


def _near(seconds_samples: int, target: float = 0.0) -> np.ndarray:
    """``n`` samples inside the tolerance band around ``target`` (wiggling, |error| <= 0.15)."""
    return target + 0.15 * np.sin(np.arange(seconds_samples))


def test_first_swing_up_exactly_one_second_hold():
    # hanging 0 .. 2.95 s (60 samples), then within 0.2 rad from t = 3.0 s to t = 4.0 s
    # inclusive (21 samples), then falling away
    phi = np.concatenate([_hanging(3.0), _near(21), _hanging(2.0)])
    assert metrics.first_swing_up_time(phi, DT) == pytest.approx(3.0, abs=1e-9)


def test_first_swing_up_hold_until_the_last_sample():
    phi = np.concatenate([_hanging(3.0), _near(21)])  # the hold ends on the last sample
    assert metrics.first_swing_up_time(phi, DT) == pytest.approx(3.0, abs=1e-9)
    assert metrics.first_swing_up_time(phi[:-1], DT) is None  # 0.95 s of data only


def test_first_swing_up_short_stay_does_not_count():
    # within from 3.0 s to 3.95 s (20 samples = 0.95 s) only
    phi = np.concatenate([_hanging(3.0), _near(20), _hanging(3.0)])
    assert metrics.first_swing_up_time(phi, DT) is None


def test_first_swing_up_later_longer_stay():
    phi = np.concatenate([_hanging(3.0), _near(20), _hanging(2.0), _near(40), _hanging(1.0)])
    # the first stay (0.95 s) is too short; the second starts at 3.0 + 1.0 + 2.0 = 6.0 s
    assert metrics.first_swing_up_time(phi, DT) == pytest.approx(6.0, abs=1e-9)


def test_first_swing_up_at_time_zero():
    phi = _near(30)
    assert metrics.first_swing_up_time(phi, DT) == 0.0


def test_first_swing_up_other_target_angle():
    target = math.pi / 4
    phi = np.concatenate([np.zeros(40), _near(25, target), np.zeros(10)])
    # upright (0) is not the target here: the only hold starts at 2.0 s
    assert metrics.first_swing_up_time(phi, DT, target=target) == pytest.approx(2.0, abs=1e-9)
    assert metrics.first_swing_up_time(phi, DT, target=0.0) == 0.0


def test_first_swing_up_target_pi_across_the_wrap():
    # hanging down means swinging across +-pi: alternate just left and right of pi
    side = np.where(np.arange(30) % 2 == 0, math.pi - 0.05, -math.pi + 0.05)
    phi = np.concatenate([np.zeros(20), side])
    assert metrics.first_swing_up_time(phi, DT, target=math.pi) == pytest.approx(1.0, abs=1e-9)


def test_first_swing_up_tolerance_and_hold_parameters():
    phi = np.concatenate([_hanging(1.0), np.full(50, 0.3)])
    assert metrics.first_swing_up_time(phi, DT) is None  # 0.3 rad is outside 0.2
    assert metrics.first_swing_up_time(phi, DT, tolerance=0.35) == pytest.approx(1.0, abs=1e-9)
    short = np.concatenate([_hanging(1.0), np.zeros(11), _hanging(1.0)])  # 0.5 s hold
    assert metrics.first_swing_up_time(short, DT) is None
    assert metrics.first_swing_up_time(short, DT, hold_s=0.5) == pytest.approx(1.0, abs=1e-9)


def test_first_swing_up_never():
    assert metrics.first_swing_up_time(_hanging(10.0), DT) is None
    assert metrics.first_swing_up_time(np.array([]), DT) is None


# ----- upright fraction, real-time factor, settled angle -------------------------------------
def test_upright_fraction():
    phi = np.concatenate([np.zeros(30), np.full(10, math.pi), [2 * math.pi - 0.05] * 10])
    assert metrics.upright_fraction(phi) == pytest.approx(40 / 50)
    assert metrics.upright_fraction(phi, target=math.pi) == pytest.approx(10 / 50)
    assert metrics.upright_fraction(np.full(8, 0.3), tolerance=0.35) == 1.0
    assert math.isnan(metrics.upright_fraction(np.array([])))


def test_real_time_factor():
    assert metrics.real_time_factor(300.0, 150.0) == pytest.approx(2.0)
    assert metrics.real_time_factor(10.0, 40.0) == pytest.approx(0.25)
    assert metrics.real_time_factor(10.0, 0.0) == math.inf


def test_settled_angle_median_abs_of_last_window():
    rng = np.random.default_rng(0)
    early = rng.uniform(-math.pi, math.pi, 400)  # anything before the window
    # last 2 s (40 samples): |phi| = 0.5 on 21 of them (some negative, some wrapped), 1.0 else
    last = np.array([0.5] * 7 + [-0.5] * 7 + [2 * math.pi - 0.5] * 7 + [1.0] * 10 + [-1.0] * 9)
    phi = np.concatenate([early, rng.permutation(last)])
    assert metrics.settled_angle(phi, DT, last_s=2.0) == pytest.approx(0.5)
    # a window longer than the run uses the whole run
    assert metrics.settled_angle(last, DT, last_s=60.0) == pytest.approx(0.5)


def test_settled_angle_ignores_data_before_the_window():
    phi = np.concatenate([np.full(1000, 2.0), np.full(40, 0.3)])
    assert metrics.settled_angle(phi, DT, last_s=2.0) == pytest.approx(0.3)
    assert metrics.settled_angle(phi, DT, last_s=60.0) == pytest.approx(2.0)


# ----- optimal resting angle -----------------------------------------------------------------
def _bisect(f, lo: float, hi: float, tol: float = 1e-13) -> float:
    flo = f(lo)
    assert flo * f(hi) < 0, "bracket must change sign"
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if f(mid) * flo > 0:
            lo, flo = mid, f(mid)
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _expected_phi_opt(preset: str, g: float, m: float, l: float) -> float:
    """The root of the first-order condition of ``-(phi - pi/4)^2 - 0.1 u(phi)^2``.

    At rest the holding control is ``u = -1.5 g / l sin(phi) / gain`` with gain 1 (paper)
    or 3 / (m l^2) (gym). d/dphi = 0 gives ``2 (pi/4 - phi) = 2 * 0.1 * c^2 sin(phi) cos(phi)``
    with ``c = 1.5 g / l / gain``. The left side falls and the right side rises on
    [0, pi/4], so there is one root there, and it is the global maximum: a negative angle
    pays the same control cost with a larger angle error, and beyond pi/4 both terms worsen.
    """
    gain = 1.0 if preset == "paper" else 3.0 / (m * l**2)
    c = 1.5 * g / l / gain

    def foc(phi: float) -> float:
        return 2 * (math.pi / 4 - phi) - 2 * 0.1 * c**2 * math.sin(phi) * math.cos(phi)

    return _bisect(foc, 0.0, math.pi / 4)


@pytest.mark.parametrize(
    ("preset", "g", "m", "l"),
    [("paper", 10.0, 1.0, 1.0), ("gym", 10.0, 1.0, 1.0), ("gym", 9.81, 2.0, 0.5)],
)
def test_optimal_resting_angle_matches_first_order_condition(preset, g, m, l):
    dynamics = PendulumDynamics(preset=preset, g=g, m=m, l=l)
    phi_opt = metrics.optimal_resting_angle(dynamics, REWARDS["diff_goal_positive"])
    expected = _expected_phi_opt(preset, g, m, l)
    grid_step = math.pi / 200000
    assert phi_opt == pytest.approx(expected, abs=1.5 * grid_step)
    assert 0 < phi_opt < math.pi / 4


def test_optimal_resting_angle_differs_between_presets():
    positive = REWARDS["diff_goal_positive"]
    paper = metrics.optimal_resting_angle(PendulumDynamics("paper"), positive)
    gym = metrics.optimal_resting_angle(PendulumDynamics("gym"), positive)
    # gym's control gain 3 makes holding cheaper, so the partner rests closer to pi/4
    assert paper == pytest.approx(_expected_phi_opt("paper", 10, 1, 1), abs=2e-5)
    assert gym == pytest.approx(_expected_phi_opt("gym", 10, 1, 1), abs=2e-5)
    assert paper < gym < math.pi / 4


def test_optimal_resting_angle_of_other_rewards():
    dyn = PendulumDynamics("gym")
    # the cooperative reward is best upright, whatever the control cost
    assert metrics.optimal_resting_angle(dyn, REWARDS["cooperative"]) == pytest.approx(
        0.0, abs=2e-5
    )
    # the symmetric reward has two optima at +-phi_opt; either one is a right answer
    sym = metrics.optimal_resting_angle(dyn, REWARDS["diff_goal_symmetric"])
    assert abs(sym) == pytest.approx(_expected_phi_opt("gym", 10, 1, 1), abs=2e-5)
