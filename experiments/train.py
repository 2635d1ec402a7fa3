"""Train controllers on the shared pendulum: ``python -m experiments.train +setup=pal``.

One Hydra job is one continuing run of real time. The run directory receives
``config.yaml`` (resolved), ``metrics.csv`` (one row per real second),
``summary.json``, ``trajectory.npz``, ``trajectory.png``, ``rollout.gif`` (the
last seconds of reality), ``weights.pt`` and, for the different-goals setup,
``value_analysis.json``.
"""

from __future__ import annotations

import logging
import random
import sys
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from agents.controllers import PALController
from experiments import metrics, outputs
from experiments.config import Config, ConfigError, register_configs, validate
from experiments.factory import build_controllers, build_env
from experiments.loggers import make_logger
from experiments.reality import RealityLoop
from experiments.value_analysis import value_analysis
from pal_zoo.rewards import make_reward

register_configs()
logging.getLogger("torchrl").setLevel(logging.WARNING)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def load_weights(controllers: dict, path: Path) -> None:
    """Continue from an earlier run: networks, optimisers and counters (buffers start empty)."""
    states = torch.load(path, weights_only=True)
    missing = sorted(set(controllers) - set(states))
    if missing:
        raise ConfigError(f"init_weights {path} holds no state for {missing}")
    for agent, controller in controllers.items():
        try:
            controller.load_state_dict(states[agent])
        except (KeyError, RuntimeError, ValueError) as err:
            raise ConfigError(
                f"init_weights {path}: the state of {agent} does not fit its "
                f"{controller.kind} controller ({str(err).splitlines()[0][:200]})"
            ) from None


def run(c: Config, run_dir: Path, resolved: dict) -> dict:
    """Run one job into ``run_dir``; returns the summary."""
    torch.set_num_threads(c.torch_threads)
    seed_everything(c.seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(resolved)))
    env = build_env(c)
    controllers = build_controllers(c, env)
    if c.init_weights is not None:
        load_weights(controllers, Path(c.init_weights))
    agents = list(env.possible_agents)
    dt = c.env.dt
    n_steps = round(c.reality.duration_s / dt)
    interval = round(c.reality.log_interval_s / dt)
    m = c.metrics
    columns = [
        "time_s",
        "phi",
        "omega",
        *[f"u_{a}" for a in agents],
        *[f"reward_{a}" for a in agents],
        "reward_mean",
        "reward_team",
        "upright",
        *[f"{a}/{k}" for a in agents for k in controllers[a].metric_names],
        *outputs.WALL_CLOCK_COLUMNS,
    ]
    csv = outputs.MetricsCSV(run_dir / "metrics.csv", columns)
    logger = make_logger(
        c.logger.backend,
        run_dir,
        resolved,
        name=f"{c.setup}-seed{c.seed}",
        mode=c.logger.mode,
        project=c.logger.project,
        entity=c.logger.entity,
        group=c.logger.group or c.setup,
        tags=list(c.logger.tags),
    )
    bar = tqdm(
        total=n_steps,
        unit="step",
        disable=not c.reality.progress,
        file=sys.stderr,
        dynamic_ncols=True,
    )

    def on_interval(loop: RealityLoop, wall_s: float) -> None:
        k1 = loop.steps_done
        row = outputs.interval_row(
            loop.phi,
            loop.controls,
            loop.rewards,
            loop.omega,
            agents,
            k1 - interval,
            k1,
            dt,
            m.target_angle,
            m.tolerance,
        )
        for a in agents:
            for key, value in controllers[a].log_metrics().items():
                row[f"{a}/{key}"] = value
        row["wall_s"] = wall_s
        row["rtf"] = metrics.real_time_factor(k1 * dt, wall_s)
        csv.write(row)
        logger.log(row, step=k1)
        bar.update(interval)
        bar.set_postfix(
            t=f"{k1 * dt:.0f}s", r=f"{row['reward_mean']:.1f}/s", rtf=f"{row['rtf']:.2f}"
        )

    try:
        summary = _run_and_write(
            c, run_dir, env, controllers, n_steps, interval, on_interval, logger
        )
    finally:
        bar.close()
        csv.close()
        logger.finish()
    return summary


def _flat(summary: dict) -> dict:
    """Summary scalars for the logger, nested dicts one level flattened (``key/sub``)."""
    out = {}
    for k, v in summary.items():
        if isinstance(v, dict):
            out.update(
                {f"{k}/{sk}": sv for sk, sv in v.items() if not isinstance(sv, (dict, list))}
            )
        elif not isinstance(v, list):
            out[k] = v
    return out


def _run_and_write(
    c: Config,
    run_dir: Path,
    env,
    controllers: dict,
    n_steps: int,
    interval: int,
    on_interval,
    logger,
) -> dict:
    """Run reality, then write the summary, trajectory, figure, GIF and weights."""
    agents = list(env.possible_agents)
    dt = c.env.dt
    m = c.metrics
    loop = RealityLoop(env, controllers, n_steps)
    wall = loop.run(c.seed, on_interval, interval)
    traj = loop.trajectory()
    traj.save(run_dir / "trajectory.npz")
    summary = outputs.run_summary(
        traj, wall, c.seed, c.setup, m.target_angle, m.tolerance, m.hold_s, m.early_window_s
    )
    summary["controllers"] = {a: controllers[a].kind for a in agents}
    summary["preset"] = c.preset
    summary["dynamics"] = c.env.dynamics
    summary["partner_error_last"] = {
        a: controllers[a].identifier.recent_error()
        for a in agents
        if isinstance(controllers[a], PALController)
    }
    if "diff_goal_positive" in c.env.rewards and isinstance(controllers[agents[0]], PALController):
        partner = make_reward(c.env.rewards[c.env.rewards.index("diff_goal_positive")])
        va = value_analysis(
            controllers[agents[0]],
            env.dynamics,
            partner,
            traj.phi,
            dt,
            m.settle_window_s,
            m.value_grid,
        )
        outputs.write_json(run_dir / "value_analysis.json", va)
        summary["value_analysis"] = va
    outputs.write_json(run_dir / "summary.json", summary)
    fig = outputs.plot_run(
        traj,
        run_dir / "trajectory.png",
        f"{c.setup} (seed {c.seed}, preset {c.preset})",
        list(env.control_limits),
        m.target_angle,
        m.tolerance,
    )
    outputs.write_rollout_gif(
        traj, run_dir / "rollout.gif", c.reality.gif_last_s, list(env.control_limits)
    )
    torch.save({a: controllers[a].state_dict() for a in agents}, run_dir / "weights.pt")
    logger.log_summary(_flat(summary))
    logger.log_image("trajectory", fig)
    return summary


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        c = validate(cfg)
        summary = run(c, run_dir, OmegaConf.to_container(cfg, resolve=True))
    except ConfigError as err:
        print(f"config error: {err}", file=sys.stderr)
        sys.exit(2)
    swing = summary["first_swing_up_time_s"]
    print(
        f"[{c.setup} seed {c.seed}] first swing-up: "
        f"{'never' if swing is None else f'{swing:.2f} s'}, "
        f"reward/s (whole run, agent mean): {summary['reward_per_s_whole_run']['mean']:.2f}, "
        f"real-time factor: {summary['real_time_factor']:.2f}, output: {run_dir}"
    )


if __name__ == "__main__":
    main()
