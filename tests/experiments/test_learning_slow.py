"""Slow learning checks (``make test-all``): the full stack, from composed configs to metrics.

Measured figures (fast preset, this 2-core machine) are in the README's
"Results" section and the issue notes; the thresholds below leave margin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from experiments import metrics
from experiments.config import register_configs, validate
from experiments.train import run

CONF = str(Path(__file__).resolve().parents[2] / "conf")
pytestmark = pytest.mark.slow


def _run(tmp_path: Path, overrides: list[str]) -> tuple[dict, dict]:
    register_configs()
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="config",
                      overrides=["logger=none", "reality.progress=false", *overrides])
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
    summary, traj = _run(tmp_path, [
        "+setup=baseline", "controllers=[baseline,scripted]", "scripted.law=zero",
        "reality.duration_s=600", "baseline.update_interval_s=0.05",
        "baseline.updates_per_round=1", "baseline.buffer_span_s=500", "seed=0"])
    swing = summary["first_swing_up_time_s"]
    assert swing is not None and swing <= 450.0, swing
    dt = float(traj["dt"])
    last = traj["phi"][-round(200 / dt):]
    assert metrics.upright_fraction(last) >= 0.8
