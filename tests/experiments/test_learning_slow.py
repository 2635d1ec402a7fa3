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


@pytest.fixture(scope="module")
def cooperative_runs(tmp_path_factory) -> dict[str, list[float]]:
    """First swing-up times of pal and oblivious (seeds 0-3, 45 s) and baseline (seeds 0-1, 300 s)."""
    tmp = tmp_path_factory.mktemp("cooperative")
    times = {}
    for setup, duration, seeds in (
        ("pal", 45, SEEDS),
        ("oblivious", 45, SEEDS),
        ("baseline", 300, SEEDS[:2]),
    ):
        times[setup] = [
            _swing_up(
                _run(tmp, [f"+setup={setup}", f"reality.duration_s={duration}", f"seed={s}"])[0]
            )
            for s in seeds
        ]
    return times


def test_pal_and_oblivious_swing_up_long_before_baseline(cooperative_runs):
    """Both simulation-based setups swing up on every seed, long before the baseline.

    Measured (fast preset, first swing-up in s, seeds 0-3): pal 23.1, 26.5, 20.5,
    27.6; oblivious 21.45, 23.15, 37.4, 18.1; baseline never within 300 s (seeds
    0, 1). Over seeds 4-7 (120 s runs, docs/results.md) one pal pair (seed 6)
    never swung up: the claim is about these seeds, not every seed.
    """
    pal, obl, base = (cooperative_runs[k] for k in ("pal", "oblivious", "baseline"))
    assert max(pal) < 45 and max(obl) < 45, (pal, obl)
    assert 5 * max(max(pal), max(obl)) < min(base), (pal, obl, base)


@pytest.mark.xfail(
    strict=True,
    reason="the paper's pal-before-oblivious ordering does not hold with the fast preset: "
    "pal swung up first on 1 of seeds 0-3 (2 of 0-7), see docs/results.md",
)
def test_pal_swings_up_before_oblivious_on_most_seeds(cooperative_runs):
    """The paper's claim, per seed: pal swings up before oblivious on at least 3 of 4 seeds.

    It does not hold (measured: pal first on seed 2 only), so the test is a strict
    xfail: it starts failing, and must be revisited, the day the claim holds.
    """
    pal, obl = cooperative_runs["pal"], cooperative_runs["oblivious"]
    assert sum(p < o for p, o in zip(pal, obl, strict=True)) >= 3, (pal, obl)


def test_identification_lets_pal_hold_against_a_biased_partner(tmp_path):
    """Beside a scripted partner pushing a constant +3, only the agent that models it holds.

    Measured (60 s): pal first swing-up at 26.1, 25.1, 20.2, 18.1 s on seeds 0-3
    (reward/s -65.9 on seed 0); oblivious never on any of them (-138.3 on seed 0).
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
