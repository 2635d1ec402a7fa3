"""Run, reload, continue: a run's weights.pt restarts every controller where it stopped."""

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from experiments.config import ConfigError, compose_config, validate
from experiments.factory import build_controllers, build_env
from experiments.train import load_weights, run

FAST = [
    "logger=none",
    "reality.progress=false",
    "reality.gif_last_s=0",
    "imagination.updates_per_round=2",
    "ddpg.warmup=32",
]


def _cfg(overrides):
    return compose_config([*FAST, *overrides])


@pytest.mark.parametrize("setup", ["pal", "baseline"])
def test_run_reload_continue(tmp_path, setup):
    first = _cfg([f"+setup={setup}", "reality.duration_s=2"])
    run(validate(first), tmp_path / "first", OmegaConf.to_container(first, resolve=True))
    weights = tmp_path / "first" / "weights.pt"
    saved = torch.load(weights, weights_only=True)

    # Reload: fresh controllers take the saved state and act as the saved ones did.
    cont = _cfg([f"+setup={setup}", "reality.duration_s=2", f"init_weights={weights}", "seed=1"])
    c = validate(cont)
    env = build_env(c)
    fresh = build_controllers(c, env)
    obs = np.array([0.3, -1.0, 0.5], dtype=np.float32)
    load_weights(fresh, weights)
    for agent, controller in fresh.items():
        learner = controller.learner
        assert learner.n_updates == saved[agent]["learner"]["n_updates"] > 0
        again = build_controllers(c, env)[agent]
        again.load_state_dict(saved[agent])
        if setup == "pal":
            assert controller.act(obs) == again.act(obs)

    # Continue: the second run starts from the saved update counts and keeps learning.
    run(c, tmp_path / "second", OmegaConf.to_container(cont, resolve=True))
    resumed = torch.load(tmp_path / "second" / "weights.pt", weights_only=True)
    for agent in saved:
        assert resumed[agent]["learner"]["n_updates"] > saved[agent]["learner"]["n_updates"]


def test_reload_rejects_weights_of_other_controllers(tmp_path):
    first = _cfg(["+setup=pal", "reality.duration_s=1"])
    run(validate(first), tmp_path / "pal", OmegaConf.to_container(first, resolve=True))
    other = validate(
        _cfg(
            [
                "+setup=baseline",
                "reality.duration_s=1",
                f"init_weights={tmp_path / 'pal' / 'weights.pt'}",
            ]
        )
    )
    with pytest.raises(ConfigError, match="init_weights .* does not fit its baseline controller"):
        run(other, tmp_path / "baseline", {})


def test_missing_weights_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="init_weights must be null or the path"):
        validate(_cfg(["+setup=pal", f"init_weights={tmp_path / 'nope.pt'}"]))
