"""Slow learning checks (``make test-all``): the full stack, from composed configs to metrics.

Measured figures (fast preset, this 2-core machine) are in the README's
"Results" section and the issue notes; the thresholds below leave margin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from experiments import metrics
from experiments.config import compose_config, validate
from experiments.train import run

pytestmark = pytest.mark.slow


def _run(tmp_path: Path, overrides: list[str]) -> tuple[dict, dict]:
    cfg = compose_config(["logger=none", "reality.progress=false", *overrides])
    c = validate(cfg)
    out = tmp_path / "_".join(o.replace("/", "-") for o in overrides)
    summary = run(c, out, OmegaConf.to_container(cfg, resolve=True))
    traj = dict(np.load(out / "trajectory.npz"))
    return summary, traj


def test_single_ddpg_learner_swings_up_and_holds_in_reality(tmp_path):
    """One DDPG learner acting and learning in reality, partner at zero.

    Budget: first swing-up within 9000 real steps (450 s), then upright at least
    80 % of the last 200 s. Measured (seed 0): first swing-up at 237 s, upright
    100 % over 300-500 s and 90 % over 700-1000 s.
    """
    summary, traj = _run(
        tmp_path,
        [
            "+setup=baseline",
            "controllers=[baseline,scripted]",
            "scripted.law=zero",
            "reality.duration_s=600",
            "baseline.update_interval_s=0.05",
            "baseline.updates_per_round=1",
            "baseline.buffer_span_s=500",
            "seed=0",
        ],
    )
    swing = summary["first_swing_up_time_s"]
    assert swing is not None and swing <= 450.0, swing
    dt = float(traj["dt"])
    last = traj["phi"][-round(200 / dt) :]
    assert metrics.upright_fraction(last) >= 0.8


SEEDS = (0, 1, 2, 3)


def _swing_up(summary: dict) -> float:
    """First swing-up time, or the run's duration when it never swung up."""
    t = summary["first_swing_up_time_s"]
    return summary["duration_s"] if t is None else t


def test_pal_and_oblivious_swing_up_long_before_baseline_and_pal_first_on_average(tmp_path):
    """The paper's ordering over seeds 0-3: pal before oblivious, both long before baseline.

    Measured (fast preset; first swing-up in s, seeds 0, 1, 2, 3):
    pal 23.1, 26.5, 20.5, 27.6 (mean 24.4); oblivious 21.45, 23.15, 37.4, 18.1
    (mean 25.0); baseline never within 300 s (seed 0). The pal-before-oblivious
    ordering holds for the mean only, carried by seed 2; per seed it holds for 1
    of 4 (see README, "Results"). The clear effect of identification is the next test.
    """
    pal = [
        _swing_up(_run(tmp_path, ["+setup=pal", "reality.duration_s=45", f"seed={s}"])[0])
        for s in SEEDS
    ]
    obl = [
        _swing_up(_run(tmp_path, ["+setup=oblivious", "reality.duration_s=45", f"seed={s}"])[0])
        for s in SEEDS
    ]
    base = [
        _swing_up(_run(tmp_path, ["+setup=baseline", "reality.duration_s=300", f"seed={s}"])[0])
        for s in SEEDS[:2]
    ]
    assert np.mean(pal) < np.mean(obl), (pal, obl)
    assert 3 * max(np.mean(pal), np.mean(obl)) < min(base), (pal, obl, base)


def test_identification_lets_pal_hold_against_a_biased_partner(tmp_path):
    """Beside a scripted partner pushing a constant +3, only the agent that models it holds.

    Measured (seed 0, 60 s): pal first swing-up at 26.1 s (reward/s -65.9);
    oblivious never (reward/s -138.3).
    """
    common = [
        "+setup=pal",
        "scripted.law=constant",
        "scripted.constant=3.0",
        "reality.duration_s=60",
        "seed=0",
    ]
    pal, _ = _run(tmp_path, ["controllers=[pal,scripted]", *common])
    obl, _ = _run(tmp_path, ["controllers=[oblivious,scripted]", *common])
    assert pal["first_swing_up_time_s"] is not None and pal["first_swing_up_time_s"] < 45
    assert _swing_up(obl) > _swing_up(pal) + 10
    assert pal["reward_per_s_whole_run"]["mean"] > obl["reward_per_s_whole_run"]["mean"]
