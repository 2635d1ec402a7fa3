"""The structured config schema (Hydra's ConfigStore) and the value checks at the edge.

Hydra composes ``conf/config.yaml`` over this schema, so a misspelt key or a
wrong type fails with Hydra's own message. :func:`validate` then checks values
and fails with a message that names the key and the allowed values. The
learning sections reuse the parameter dataclasses of ``agents`` so each
hyperparameter is declared once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from agents.controllers import BaselineParams, real_steps
from agents.ddpg import DDPGParams
from agents.imagination import ImaginationParams
from agents.params import require
from agents.partner import PartnerParams
from agents.scripted import ScriptedParams
from pal_zoo.dynamics import DYNAMICS_PRESETS
from pal_zoo.rewards import REWARDS

CONTROLLER_KINDS = ("pal", "oblivious", "baseline", "scripted")
LOGGER_BACKENDS = ("wandb", "none")
WANDB_MODES = ("offline", "online", "disabled")


class ConfigError(ValueError):
    """A config value outside its allowed range; the message names the key."""


@dataclass
class EnvConfig:
    n_agents: int = 2
    dynamics: str = "paper"
    control_limit: float = 5.0
    total_control_limit: float = 10.0
    rewards: list[str] = field(default_factory=lambda: ["cooperative", "cooperative"])
    dt: float = 0.05
    g: float = 10.0
    m: float = 1.0
    l: float = 1.0
    max_speed: float = 8.0
    reset_phi_range: list[float] = field(default_factory=lambda: [-math.pi, math.pi])
    reset_omega_range: list[float] = field(default_factory=lambda: [-8.0, 8.0])
    observe_partner_action: bool = True


@dataclass
class RealityConfig:
    duration_s: float = 300.0
    log_interval_s: float = 1.0
    gif_last_s: float = 10.0
    progress: bool = True


@dataclass
class MetricsConfig:
    target_angle: float = 0.0
    tolerance: float = 0.2
    hold_s: float = 1.0
    early_window_s: float = 300.0
    settle_window_s: float = 60.0
    value_grid: int = 201


@dataclass
class LoggerConfig:
    backend: str = "wandb"
    mode: str = "offline"
    project: str = "pal-zoo"
    entity: str | None = None
    group: str | None = None
    tags: list[str] = field(default_factory=list)


@dataclass
class Config:
    seed: int = 0
    setup: str = "default"
    preset: str = MISSING
    torch_threads: int = 1
    init_weights: str | None = None
    controllers: list[str] = field(default_factory=lambda: ["pal", "pal"])
    env: EnvConfig = field(default_factory=EnvConfig)
    reality: RealityConfig = field(default_factory=RealityConfig)
    ddpg: DDPGParams = field(default_factory=DDPGParams)
    partner: PartnerParams = field(default_factory=PartnerParams)
    imagination: ImaginationParams = field(default_factory=ImaginationParams)
    baseline: BaselineParams = field(default_factory=BaselineParams)
    scripted: ScriptedParams = field(default_factory=ScriptedParams)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)


CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


def register_configs() -> None:
    ConfigStore.instance().store(name="base_config", node=Config)


def compose_config(overrides: list[str], config_dir: Path = CONF_DIR) -> DictConfig:
    """Compose ``conf/config.yaml`` with overrides outside a Hydra app (benchmarks, tests)."""
    from hydra import compose, initialize_config_dir

    register_configs()
    with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def _need(ok: bool, key: str, allowed: str, value) -> None:
    require(ok, key, allowed, value, error=ConfigError)


def _need_multiple(key: str, value: float, dt: float) -> None:
    try:
        real_steps(value, dt, key)
    except ValueError:
        raise ConfigError(
            f"{key} must be a positive multiple of env.dt={dt}, got {value!r}"
        ) from None


def _unknown_keys(given: dict, schema: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in given.items():
        if k not in schema:
            out.append(f"{prefix}{k}")
        elif isinstance(v, dict) and isinstance(schema[k], dict):
            out += _unknown_keys(v, schema[k], f"{prefix}{k}.")
    return out


def validate(cfg: DictConfig | Config) -> Config:
    """Check every value; return the config as the typed dataclass tree."""
    if isinstance(cfg, DictConfig):
        # ``+key=value`` appends even to the structured schema; to_object would drop it silently.
        schema = OmegaConf.to_container(OmegaConf.structured(Config))
        unknown = _unknown_keys(OmegaConf.to_container(cfg), schema)
        if unknown:
            raise ConfigError(f"{unknown[0]} is not a config key (misspelt?); see conf/config.yaml")
    c: Config = OmegaConf.to_object(cfg) if isinstance(cfg, DictConfig) else cfg
    e = c.env
    _need(e.n_agents >= 1, "env.n_agents", "an integer >= 1", e.n_agents)
    _need(e.dynamics in DYNAMICS_PRESETS, "env.dynamics", f"one of {DYNAMICS_PRESETS}", e.dynamics)
    for key in ("dt", "control_limit", "total_control_limit", "g", "m", "l", "max_speed"):
        value = getattr(e, key)
        _need(math.isfinite(value) and value > 0, f"env.{key}", "a positive number", value)
    _need(
        len(e.rewards) == e.n_agents,
        "env.rewards",
        f"a list of {e.n_agents} reward names",
        list(e.rewards),
    )
    for r in e.rewards:
        _need(r in REWARDS, "env.rewards", f"names from {sorted(REWARDS)}", r)
    for key in ("reset_phi_range", "reset_omega_range"):
        rng = list(getattr(e, key))
        _need(len(rng) == 2 and rng[0] < rng[1], f"env.{key}", "[low, high] with low < high", rng)
    _need(
        len(c.controllers) == e.n_agents,
        "controllers",
        f"a list of {e.n_agents} controller kinds (one per agent)",
        list(c.controllers),
    )
    for kind in c.controllers:
        _need(kind in CONTROLLER_KINDS, "controllers", f"kinds from {CONTROLLER_KINDS}", kind)
    if "baseline" in c.controllers:
        _need(
            e.observe_partner_action,
            "env.observe_partner_action",
            "true when a baseline controller is used (it observes its partners' controls)",
            e.observe_partner_action,
        )
    r = c.reality
    _need(r.duration_s > 0, "reality.duration_s", "> 0 seconds", r.duration_s)
    _need_multiple("reality.duration_s", r.duration_s, e.dt)
    _need_multiple("reality.log_interval_s", r.log_interval_s, e.dt)
    _need(r.gif_last_s >= 0, "reality.gif_last_s", ">= 0 seconds (0: no GIF)", r.gif_last_s)
    _need(c.torch_threads >= 1, "torch_threads", "an integer >= 1", c.torch_threads)
    if c.init_weights is not None:
        _need(
            Path(c.init_weights).is_file(),
            "init_weights",
            "null or the path of an earlier run's weights.pt",
            c.init_weights,
        )
    _need_multiple("imagination.round_interval_s", c.imagination.round_interval_s, e.dt)
    _need_multiple("baseline.update_interval_s", c.baseline.update_interval_s, e.dt)
    _need_multiple("baseline.buffer_span_s", c.baseline.buffer_span_s, e.dt)
    m = c.metrics
    _need(m.tolerance > 0, "metrics.tolerance", "> 0 rad", m.tolerance)
    _need(m.hold_s > 0, "metrics.hold_s", "> 0 seconds", m.hold_s)
    _need(m.early_window_s > 0, "metrics.early_window_s", "> 0 seconds", m.early_window_s)
    _need(m.settle_window_s > 0, "metrics.settle_window_s", "> 0 seconds", m.settle_window_s)
    _need(m.value_grid >= 2, "metrics.value_grid", "an integer >= 2", m.value_grid)
    lg = c.logger
    _need(lg.backend in LOGGER_BACKENDS, "logger.backend", f"one of {LOGGER_BACKENDS}", lg.backend)
    _need(lg.mode in WANDB_MODES, "logger.mode", f"one of {WANDB_MODES}", lg.mode)
    for section, prefix in (
        (c.ddpg, "ddpg"),
        (c.partner, "partner"),
        (c.imagination, "imagination"),
        (c.baseline, "baseline"),
        (c.scripted, "scripted"),
    ):
        try:
            section.validate(prefix)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    return c
