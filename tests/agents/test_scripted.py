"""Scripted partner laws: values on hand-computed points, clipping, switching, blending.

energy_pd alone on the single-agent pendulum from hanging almost at rest
(pi, 0.1), measured: holds |phi| < 0.2 from t = 2.5 s (paper, limit 10),
3.3 s (paper, limit 5), 0.75 s (gym, limit 10) and 3.2 s (gym, limit 2), and
stays there. From exactly (pi, 0) the pump term is zero (omega = 0) and the
pendulum stays hanging: the law needs some motion to start.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.scripted import BASE_LAWS, LAWS, ScriptedParams, make_law
from pal_zoo import shared_pendulum_v0
from pal_zoo.dynamics import PendulumDynamics

PAPER = PendulumDynamics(preset="paper")
GYM = PendulumDynamics(preset="gym")


def law(limit=5.0, dynamics=PAPER, **kw):
    return make_law(ScriptedParams(**kw), limit, dynamics)


def test_zero_and_constant():
    assert law(law="zero")(3.0, 1.0, -2.0) == 0.0
    assert law(law="constant", constant=2.5)(0.0, 0.0, 0.0) == 2.5
    assert law(law="constant", constant=2.5)(100.0, 3.0, 8.0) == 2.5
    assert law(law="constant", constant=9.0)(0.0, 0.0, 0.0) == 5.0  # clipped
    assert law(law="constant", constant=-9.0, limit=2.0)(0.0, 0.0, 0.0) == -2.0


@pytest.mark.parametrize(
    "phi, omega, expected",
    [
        (math.pi / 2, 0.0, -4.820137900379084),  # -5 tanh(2)
        (0.0, 2.0, -3.8079707797788243),  # -5 tanh(1)
        (-math.pi / 6, 1.0, 2.3105857863000487),  # -5 tanh(-0.5)
        (0.0, 0.0, 0.0),
        (math.pi / 2 + 2 * math.pi, 0.0, -4.820137900379084),  # periodic in phi
    ],
)
def test_tanh_feedback_values(phi, omega, expected):
    f = law(law="tanh_feedback", gain_phi=2.0, gain_omega=0.5)
    assert f(0.0, phi, omega) == pytest.approx(expected, abs=1e-12)
    assert f(50.0, phi, omega) == pytest.approx(expected, abs=1e-12)  # no time dependence


def test_tanh_feedback_gains():
    f = law(law="tanh_feedback", gain_phi=-1.0, gain_omega=0.0, limit=3.0)
    assert f(0.0, math.pi / 2, 5.0) == pytest.approx(3 * math.tanh(1.0))


@pytest.mark.parametrize(
    "dynamics, limit, phi, omega, expected",
    [
        # PD zone (|phi| < 0.4): -(kp phi + kd omega) / control_gain, kp 40, kd 8.
        (PAPER, 10.0, 0.1, -0.5, 0.0),
        (PAPER, 20.0, 0.2, 0.5, -12.0),
        (PAPER, 10.0, 0.2, 0.5, -10.0),  # clipped
        (GYM, 10.0, 0.2, 0.5, -4.0),  # gain 3
        (PAPER, 20.0, 0.2 + 2 * math.pi, 0.5, -12.0),  # the angle is wrapped
        (PAPER, 20.0, -0.1, 0.25, 2.0),
        # Energy pump: limit tanh(2 (g - (omega^2 / 2 + g cos phi)) omega), g = 15.
        (PAPER, 10.0, 1.0, 0.1, 8.805235437668502),
        (PAPER, 10.0, 1.0, -0.1, -8.805235437668502),
        (PAPER, 5.0, 1.0, 0.1, 4.402617718834251),
        (PAPER, 10.0, math.pi, 0.0, 0.0),  # hanging at rest: nothing to pump
        (PAPER, 10.0, math.pi / 2, 10.0, -10.0),  # too much energy: brake
        (PAPER, 10.0, math.pi / 2, 1.0, 10.0),  # too little: push along omega
    ],
)
def test_energy_pd_values(dynamics, limit, phi, omega, expected):
    f = law(law="energy_pd", limit=limit, dynamics=dynamics)
    assert f(0.0, phi, omega) == pytest.approx(expected, abs=1e-9)


def test_switching_time():
    f = law(
        law="switching",
        first="tanh_feedback",
        second="tanh_feedback",
        second_gain_phi=-2.0,
        switch_time_s=30.0,
    )
    before, after = -4.820137900379084, 4.820137900379084
    assert f(0.0, math.pi / 2, 0.0) == pytest.approx(before)
    assert f(29.999, math.pi / 2, 0.0) == pytest.approx(before)
    assert f(30.0, math.pi / 2, 0.0) == pytest.approx(after)
    assert f(1000.0, math.pi / 2, 0.0) == pytest.approx(after)


def test_switching_defaults_to_energy_pd():
    f = law(law="switching", switch_time_s=1.0, limit=10.0)
    pd = law(law="energy_pd", limit=10.0)
    tf = law(law="tanh_feedback", limit=10.0)
    for phi, omega in [(0.1, 0.3), (1.0, 0.1), (2.5, -3.0)]:
        assert f(0.5, phi, omega) == tf(0.5, phi, omega)
        assert f(1.5, phi, omega) == pd(1.5, phi, omega)


def test_blending_weight():
    period = 60.0
    kw = dict(first="constant", second="tanh_feedback", constant=2.0, blend_period_s=period)
    f = law(law="blending", **kw)
    second = law(law="tanh_feedback", gain_phi=-2.0)  # second_gain_phi (default -2)
    x = (math.pi / 2, 0.0)
    assert f(0.0, *x) == pytest.approx(2.0)  # weight 0: the first law
    assert f(period / 2, *x) == pytest.approx(second(0.0, *x))  # weight 1: the second
    assert f(period / 4, *x) == pytest.approx(0.5 * 2.0 + 0.5 * second(0.0, *x))
    assert f(period, *x) == pytest.approx(2.0)  # periodic
    # The weight moves smoothly: 0.5 - 0.5 cos(2 pi t / T).
    w = 0.5 - 0.5 * math.cos(2 * math.pi * 10.0 / period)
    assert f(10.0, *x) == pytest.approx((1 - w) * 2.0 + w * second(0.0, *x))


@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("limit", [1.0, 5.0])
def test_every_law_stays_within_its_limit(name, limit):
    f = law(law=name, limit=limit, constant=7.0, switch_time_s=5.0, blend_period_s=10.0)
    rng = np.random.default_rng(0)
    values = [
        f(t, phi, omega)
        for t, phi, omega in zip(
            rng.uniform(0, 20, 2000), rng.uniform(-10, 10, 2000), rng.uniform(-20, 20, 2000)
        )
    ]
    assert max(abs(v) for v in values) <= limit
    assert all(isinstance(v, float) for v in values)
    if name != "zero":
        assert max(abs(v) for v in values) == pytest.approx(limit)  # saturates somewhere


@pytest.mark.parametrize(
    "key, value",
    [
        ("law", "pid"),
        ("first", "switching"),
        ("second", "foo"),
        ("switch_time_s", -1.0),
        ("blend_period_s", 0.0),
    ],
)
def test_validate_names_the_key(key, value):
    with pytest.raises(ValueError, match=rf"scripted\.{key} must be"):
        ScriptedParams(**{key: value}).validate()
    with pytest.raises(ValueError, match=rf"scripted\.{key}"):
        make_law(ScriptedParams(**{key: value}), 5.0, PAPER)


def test_base_laws_are_laws():
    assert set(BASE_LAWS) < set(LAWS)
    for name in BASE_LAWS:
        ScriptedParams(law=name, first=name, second=name).validate()


def hold_time(preset: str, limit: float, start=(math.pi, 0.1), seconds=30.0):
    """First time from which |phi| < 0.2 for >= 2 s, and whether it stays up to the end."""
    env = shared_pendulum_v0.parallel_env(n_agents=1, dynamics=preset, control_limit=limit)
    f = make_law(ScriptedParams(law="energy_pd"), limit, env.dynamics)
    obs, _ = env.reset(options={"state": start})
    steps = round(seconds / env.dynamics.dt)
    phis = []
    for k in range(steps):
        o = obs["agent_0"]
        u = f(k * env.dynamics.dt, float(o[0]), float(o[1]))
        assert abs(u) <= limit
        obs, *_ = env.step({"agent_0": np.array([u])})
        phis.append(abs(float(obs["agent_0"][0])))
    up = np.array(phis) < 0.2
    need = round(2.0 / env.dynamics.dt)
    for k in range(steps - need + 1):
        if up[k : k + need].all():
            return (k + 1) * env.dynamics.dt, bool(up[k:].all())
    return None, False


@pytest.mark.parametrize("preset, limit", [("paper", 10.0), ("paper", 5.0), ("gym", 10.0)])
def test_energy_pd_swings_up_and_holds(preset, limit):
    """From hanging (pi, 0.1): |phi| < 0.2 for >= 2 s within 30 s, and stays (measured 2.5-3.3 s)."""
    first, stays = hold_time(preset, limit)
    assert first is not None and first < 28.0
    assert stays
    assert first < 10.0  # measured 2.5 s (paper, 10), 3.3 s (paper, 5), 0.75 s (gym, 10)


def test_energy_pd_holds_upright_start():
    first, stays = hold_time("paper", 10.0, start=(0.05, 0.0), seconds=5.0)
    assert first == pytest.approx(0.05) and stays
