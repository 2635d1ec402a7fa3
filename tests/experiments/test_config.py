"""The Hydra config tree and experiments.config.validate, on configs composed from conf/."""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException, HydraException, MissingConfigException
from omegaconf import OmegaConf

from agents.controllers import BaselineController, PALController
from agents.ddpg import DDPGParams
from experiments.config import Config, ConfigError, compose_config, register_configs, validate
from experiments.factory import build_controllers, build_env

CONF_DIR = (Path(__file__).resolve().parents[2] / "conf").resolve()
SETUPS = ("baseline", "oblivious", "pal", "pal_diff_reward")
PRESETS = ("paper", "fast")

register_configs()


def _compose(overrides: list[str], config_dir: Path = CONF_DIR):
    return compose_config(overrides, config_dir)


def _flatten(node, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in node.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _yaml_values(path: Path) -> dict[str, object]:
    data = OmegaConf.to_container(OmegaConf.load(path))
    data.pop("defaults", None)
    return _flatten(data)


def _get(cfg, dotted: str):
    return OmegaConf.select(cfg, dotted, throw_on_missing=True)


# ----- every setup and preset composes and validates -----------------------------------------
def test_default_config_validates():
    c = validate(_compose([]))
    assert isinstance(c, Config)
    assert isinstance(c.ddpg, DDPGParams)
    assert c.setup == "default" and c.preset == "fast"
    assert c.controllers == ["pal", "pal"]
    assert c.logger.backend == "wandb" and c.logger.mode == "offline"


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("setup", SETUPS)
def test_every_setup_and_preset_validates(setup, preset):
    cfg = _compose([f"+setup={setup}", f"preset={preset}"])
    c = validate(cfg)
    assert isinstance(c, Config)
    assert c.setup == setup
    assert c.preset == preset
    assert len(c.controllers) == c.env.n_agents == len(c.env.rewards)


@pytest.mark.parametrize("setup", SETUPS)
def test_setup_overlays_its_yaml(setup):
    """Every value the setup yaml sets is in the composed config, over either preset."""
    values = _yaml_values(CONF_DIR / "setup" / f"{setup}.yaml")
    assert values, "a setup yaml must set something"
    for preset in PRESETS:
        cfg = _compose([f"+setup={setup}", f"preset={preset}"])
        for key, value in values.items():
            assert _get(cfg, key) == value, (setup, preset, key)


@pytest.mark.parametrize("preset", PRESETS)
def test_preset_overlays_its_yaml(preset):
    values = _yaml_values(CONF_DIR / "preset" / f"{preset}.yaml")
    assert values["preset"] == preset
    cfg = _compose([f"preset={preset}"])
    for key, value in values.items():
        assert _get(cfg, key) == value, (preset, key)


def test_presets_differ_where_documented():
    paper, fast = validate(_compose(["preset=paper"])), validate(_compose(["preset=fast"]))
    assert paper.ddpg.actor_cells == [16, 16, 16] and fast.ddpg.actor_cells == [64, 64]
    assert paper.ddpg.noise == "ou" and fast.ddpg.noise == "gaussian"
    assert paper.imagination.n_envs == 1 and fast.imagination.n_envs == 64
    assert paper.imagination.updates_per_round == 200 and fast.imagination.updates_per_round == 8
    assert paper.partner.span_s == 100.0 and fast.partner.span_s == 20.0


def test_setup_contents():
    base = validate(_compose(["+setup=baseline"]))
    assert base.controllers == ["baseline", "baseline"]
    assert base.env.observe_partner_action is True
    assert base.env.rewards == ["cooperative", "cooperative"]

    obl = validate(_compose(["+setup=oblivious"]))
    assert obl.controllers == ["oblivious", "oblivious"]
    assert obl.env.rewards == ["cooperative", "cooperative"]

    pal = validate(_compose(["+setup=pal"]))
    assert pal.controllers == ["pal", "pal"]
    assert pal.env.control_limit == 5.0

    for preset in PRESETS:
        diff = validate(_compose(["+setup=pal_diff_reward", f"preset={preset}"]))
        assert diff.controllers == ["pal", "pal"]
        assert diff.env.rewards == ["diff_goal_symmetric", "diff_goal_positive"]
        # the limits are widened to [-10, 10] (and the gym total limit with them)
        assert diff.env.control_limit == 10.0
        assert diff.env.total_control_limit == 20.0
        # the setup's partner schedule wins over either preset's
        assert diff.partner.span_s == 100.0 and diff.partner.fraction == 0.02


def test_command_line_overrides_win_over_setups():
    c = validate(_compose(["+setup=pal_diff_reward", "env.control_limit=7.0", "seed=3"]))
    assert c.env.control_limit == 7.0
    assert c.seed == 3


@pytest.mark.parametrize("setup", SETUPS)
def test_factory_builds_what_the_setup_names(setup):
    c = validate(_compose([f"+setup={setup}"]))
    env = build_env(c)
    controllers = build_controllers(c, env)
    assert list(controllers) == env.possible_agents
    assert [controllers[a].kind for a in env.possible_agents] == c.controllers
    expected_type = BaselineController if setup == "baseline" else PALController
    assert all(isinstance(ctrl, expected_type) for ctrl in controllers.values())
    assert env.control_limits == (c.env.control_limit,) * c.env.n_agents
    assert [r.name for r in env.rewards] == c.env.rewards


# ----- bad values: ConfigError naming the key ------------------------------------------------
BAD_VALUES = [
    (["reality.duration_s=-5"], "reality.duration_s"),
    (["reality.duration_s=0"], "reality.duration_s"),
    (["reality.duration_s=1.01"], "reality.duration_s"),  # not a multiple of dt = 0.05
    (["reality.log_interval_s=0.33"], "reality.log_interval_s"),
    (["controllers=[pal]"], "controllers"),
    (["controllers=[pal,pal,pal]"], "controllers"),
    (["controllers=[pal,nope]"], "controllers"),
    (["env.rewards=[cooperative,nope]"], "env.rewards"),
    (["env.rewards=[cooperative]"], "env.rewards"),
    (["+setup=baseline", "env.observe_partner_action=false"], "env.observe_partner_action"),
    (
        ["controllers=[pal,baseline]", "env.observe_partner_action=false"],
        "env.observe_partner_action",
    ),
    (["ddpg.noise=foo"], "ddpg.noise"),
    (["imagination.round_interval_s=0.07"], "imagination.round_interval_s"),
    (["env.dynamics=mujoco"], "env.dynamics"),
    (["env.dt=-0.05"], "env.dt"),
    (["env.reset_phi_range=[1.0,-1.0]"], "env.reset_phi_range"),
    (["env.n_agents=3"], "env.rewards"),  # three agents need three rewards
    (["logger.backend=tensorboard"], "logger.backend"),
    (["metrics.tolerance=0"], "metrics.tolerance"),
    (["torch_threads=0"], "torch_threads"),
    (["+reality.duraton_s=3"], "reality.duraton_s"),  # '+' appends past the schema
]


@pytest.mark.parametrize(("overrides", "key"), BAD_VALUES, ids=[k for _, k in BAD_VALUES])
def test_bad_values_raise_config_error_naming_the_key(overrides, key):
    cfg = _compose(overrides)  # composes: the value has the right type
    with pytest.raises(ConfigError, match=re.escape(key)):
        validate(cfg)


def test_config_error_names_the_bad_value_and_what_is_allowed():
    with pytest.raises(ConfigError) as err:
        validate(_compose(["ddpg.noise=foo"]))
    msg = str(err.value)
    assert "'foo'" in msg and "gaussian" in msg and "ou" in msg
    with pytest.raises(ConfigError) as err:
        validate(_compose(["controllers=[pal,nope]"]))
    assert "'nope'" in str(err.value) and "baseline" in str(err.value)


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


def test_validate_accepts_a_dataclass_too():
    c = validate(_compose(["+setup=pal"]))
    assert validate(c) is c
    bad = dataclasses.replace(c, reality=dataclasses.replace(c.reality, duration_s=-1.0))
    with pytest.raises(ConfigError, match="reality.duration_s"):
        validate(bad)


# ----- misspelt keys and wrong types fail at compose time ------------------------------------
@pytest.mark.parametrize(
    "override",
    [
        "reality.duraton_s=3",  # misspelt key
        "ddpg.nosie=ou",
        "reality.duration_s=abc",  # wrong types
        "env.n_agents=two",
        "controllers=pal",
        "env.observe_partner_action=maybe",
    ],
)
def test_misspelt_key_or_wrong_type_fails_at_compose(override):
    with pytest.raises(ConfigCompositionException):
        _compose([override])


@pytest.mark.parametrize("override", ["+setup=nope", "preset=nope", "logger=nope"])
def test_unknown_group_option_fails_at_compose(override):
    with pytest.raises(MissingConfigException, match="nope"):
        _compose([override])


def test_misspelt_key_or_wrong_type_in_a_yaml_file_fails(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    (conf / "setup" / "typo.yaml").write_text("# @package _global_\nreality:\n  duraton_s: 3.0\n")
    (conf / "setup" / "wrong_type.yaml").write_text("# @package _global_\nenv:\n  n_agents: two\n")
    with pytest.raises(HydraException, match="duraton_s"):
        _compose(["+setup=typo"], conf)
    with pytest.raises(HydraException, match="n_agents"):
        _compose(["+setup=wrong_type"], conf)
    # the copy itself is fine: the failures come from the bad files
    assert validate(_compose(["+setup=pal"], conf)).setup == "pal"


# ----- conf/config.yaml documents every key --------------------------------------------------
KEY_LINE = re.compile(r"^(?P<indent>\s*)(?P<key>[A-Za-z_][\w]*):(?P<rest>.*)$")


def _config_lines() -> list[tuple[int, str]]:
    """(line number, line) of conf/config.yaml outside ``defaults:`` and ``hydra:``."""
    out, section = [], None
    for n, line in enumerate((CONF_DIR / "config.yaml").read_text().splitlines(), 1):
        m = KEY_LINE.match(line)
        if m and not m["indent"]:
            section = m["key"]
        if section in ("defaults", "hydra") or not line.strip() or line.lstrip().startswith("#"):
            continue
        out.append((n, line))
    return out


def test_every_key_in_config_yaml_has_a_comment():
    missing = []
    checked = 0
    for n, line in _config_lines():
        m = KEY_LINE.match(line)
        assert m, f"conf/config.yaml:{n}: not a `key: value` line: {line!r}"
        if not m["rest"].split("#")[0].strip():
            continue  # a section header: its keys below carry the comments
        checked += 1
        if "#" not in m["rest"] or not m["rest"].split("#", 1)[1].strip():
            missing.append(f"conf/config.yaml:{n}: {line.strip()}")
    assert checked > 80  # every section's keys were seen
    assert not missing, "keys without a trailing comment:\n" + "\n".join(missing)


def _schema_leaves(node, prefix: str = "") -> set[str]:
    out = set()
    for f in dataclasses.fields(node):
        value = getattr(node, f.name)
        if dataclasses.is_dataclass(value):
            out |= _schema_leaves(value, f"{prefix}{f.name}.")
        else:
            out.add(f"{prefix}{f.name}")
    return out


def test_config_yaml_lists_every_schema_key():
    """The documented default run is complete: every key of the schema is set (and commented)
    in conf/config.yaml, except the preset's name and the logger section (conf/logger/)."""
    data = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "config.yaml"))
    data.pop("defaults")
    data.pop("hydra")
    listed = set(_flatten(data))
    schema = _schema_leaves(Config(preset="fast"))
    expected = {k for k in schema if k != "preset" and not k.startswith("logger.")}
    assert expected - listed == set(), "schema keys missing from conf/config.yaml"
    assert listed - schema == set(), "conf/config.yaml keys the schema does not have"
    logger_keys = {f"logger.{k}" for k in _yaml_values(CONF_DIR / "logger" / "wandb.yaml")}
    assert logger_keys == {k for k in schema if k.startswith("logger.")}


def test_defaults_in_config_yaml_are_valid_numbers():
    c = validate(_compose([]))
    assert c.env.reset_phi_range == pytest.approx([-math.pi, math.pi])
    assert c.reality.duration_s == 300.0
