"""End-to-end runs of ``python -m experiments.train`` in subprocesses.

Each process costs about 5 s of start-up (imports), so the module starts every run it needs
at once, a few at a time, and each test waits for the runs it checks.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from PIL import Image

from experiments import metrics
from experiments.config import Config, validate
from experiments.factory import build_controllers, build_env
from experiments.outputs import WALL_CLOCK_COLUMNS

REPO = Path(__file__).resolve().parents[2]
SETUPS = ("baseline", "oblivious", "pal", "pal_diff_reward")
AGENTS = ("agent_0", "agent_1")
FAST = ["imagination.updates_per_round=2", "ddpg.warmup=32"]  # the fast preset, fewer updates
RUN_FILES = (
    "config.yaml",
    "metrics.csv",
    "summary.json",
    "trajectory.npz",
    "trajectory.png",
    "rollout.gif",
    "weights.pt",
)
CONTROLLER_METRICS = {
    "pal": ("loss_actor", "loss_value", "partner_error", "updates"),
    "oblivious": ("loss_actor", "loss_value", "partner_error", "updates"),
    "baseline": ("loss_actor", "loss_value", "updates"),
}


@dataclass
class Run:
    dir: Path
    proc: subprocess.CompletedProcess

    @property
    def summary(self) -> dict:
        return json.loads((self.dir / "summary.json").read_text())

    def rows(self) -> list[dict[str, str]]:
        with open(self.dir / "metrics.csv", newline="") as f:
            return list(csv.DictReader(f))

    def columns(self) -> list[str]:
        with open(self.dir / "metrics.csv", newline="") as f:
            return next(csv.reader(f))

    def ok(self) -> Run:
        assert self.proc.returncode == 0, (
            f"exit {self.proc.returncode}\nstdout:\n{self.proc.stdout}\nstderr:\n{self.proc.stderr}"
        )
        return self


def _train(args: list[str], run_dir: Path, extra_env: dict[str, str] | None = None) -> Run:
    env = {k: v for k, v in os.environ.items() if not k.startswith("WANDB_")}
    env.update(
        WANDB_CONFIG_DIR=str(run_dir.parent / "wandb-config"),
        WANDB_CACHE_DIR=str(run_dir.parent / "wandb-cache"),
        WANDB_DATA_DIR=str(run_dir.parent / "wandb-data"),
        HYDRA_FULL_ERROR="0",
    )
    env.update(extra_env or {})
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.train", *args, "reality.progress=false"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return Run(run_dir, proc)


def _single(name: str, args: list[str]):
    def start(root: Path) -> Run:
        run_dir = root / name
        return _train([*args, f"hydra.run.dir={run_dir}"], run_dir)

    return start


def _multirun(root: Path) -> Run:
    sweep = root / "sweep"
    args = ["-m", "+setup=baseline", "seed=0,1", "reality.duration_s=2", "logger=none"]
    return _train([*args, f"hydra.sweep.dir={sweep}"], sweep)


RUNS = {
    # slowest first, so the pool finishes together
    "paper": _single(
        "paper",
        [
            "preset=paper",
            "+setup=pal",
            "reality.duration_s=1",
            "imagination.steps_per_round=20",
            "imagination.updates_per_round=20",
            "logger=none",
        ],
    ),
    **{
        setup: _single(setup, [f"+setup={setup}", "reality.duration_s=3", "logger=none", *FAST])
        for setup in SETUPS
    },
    "pal_again": _single("pal_again", ["+setup=pal", "reality.duration_s=3", "logger=none", *FAST]),
    "pal_seed1": _single(
        "pal_seed1", ["+setup=pal", "seed=1", "reality.duration_s=3", "logger=none", *FAST]
    ),
    "wandb": _single("wandb", ["+setup=oblivious", "reality.duration_s=2", *FAST]),
    "multirun": _multirun,
    "bad_setup": _single("bad_setup", ["+setup=nope"]),
    "bad_type": _single("bad_type", ["reality.duration_s=abc"]),
    "bad_value": _single("bad_value", ["reality.duration_s=-5"]),
}


# the runs each test checks (test function name -> run names; parametrized by setup: that run)
NEEDS = {
    "test_pal_diff_reward_value_analysis": ("pal_diff_reward",),
    "test_default_logger_writes_a_wandb_offline_run": ("wandb",),
    "test_multirun_writes_one_job_dir_per_seed": ("multirun",),
    "test_same_seed_same_run_other_seed_other_run": ("pal", "pal_again", "pal_seed1"),
    "test_unknown_setup_fails_readably": ("bad_setup",),
    "test_wrong_type_fails_readably": ("bad_type",),
    "test_negative_duration_fails_readably": ("bad_value",),
    "test_paper_preset_runs": ("paper",),
}


class Runs:
    """The module's runs, started in parallel; ``runs[name]`` waits for one (starting it if
    no selected test asked for it up front)."""

    def __init__(self, root: Path, names: set[str]):
        self.root = root
        self.pool = ThreadPoolExecutor(max_workers=max(2, min(4, os.cpu_count() or 2)))
        self.futures: dict[str, Future] = {}
        for name in RUNS:  # in RUNS order: slowest first
            if name in names:
                self._start(name)

    def _start(self, name: str) -> Future:
        if name not in self.futures:
            self.futures[name] = self.pool.submit(RUNS[name], self.root)
        return self.futures[name]

    def __getitem__(self, name: str) -> Run:
        return self._start(name).result()


@pytest.fixture(scope="module")
def runs(request, tmp_path_factory) -> Runs:
    names: set[str] = set()
    for item in request.session.items:
        if item.module is request.module:
            params = getattr(item, "callspec", None)
            if params is not None and "setup" in params.params:
                names.add(params.params["setup"])
            names.update(NEEDS.get(item.originalname, ()))
    pool = Runs(tmp_path_factory.mktemp("train"), names)
    yield pool
    pool.pool.shutdown(wait=True, cancel_futures=True)


def _numbers(value, path: str = ""):
    """Every number in a JSON tree, with its path."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{path}.{k}" if path else k)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{path}[{i}]")
    elif value is None or (isinstance(value, (int, float)) and not isinstance(value, bool)):
        yield path, value


def _check_summary_finite(summary: dict) -> None:
    for path, value in _numbers(summary):
        if path == "first_swing_up_time_s" and value is None:
            continue
        assert value is not None and math.isfinite(value), f"summary {path} = {value!r}"


def _load_config(run_dir: Path) -> Config:
    saved = OmegaConf.load(run_dir / "config.yaml")
    return validate(OmegaConf.merge(OmegaConf.structured(Config), saved))


# ----- the four setups -----------------------------------------------------------------------
@pytest.mark.parametrize("setup", SETUPS)
def test_setup_runs_and_writes_its_outputs(runs, setup):
    run = runs[setup].ok()
    expected_files = set(RUN_FILES) | (
        {"value_analysis.json"} if setup == "pal_diff_reward" else set()
    )
    present = {p.name for p in run.dir.iterdir() if p.is_file()}
    assert expected_files <= present, f"missing {expected_files - present}"
    if setup != "pal_diff_reward":
        assert "value_analysis.json" not in present
    assert not (run.dir / "wandb").exists()  # logger=none
    assert "first swing-up" in run.proc.stdout and str(run.dir) in run.proc.stdout

    # config.yaml: the resolved config of this run, loadable into the schema again
    c = _load_config(run.dir)
    assert c.setup == setup and c.preset == "fast" and c.seed == 0
    assert c.reality.duration_s == 3.0 and c.imagination.updates_per_round == 2
    kinds = c.controllers

    # summary.json
    s = run.summary
    _check_summary_finite(s)
    assert s["setup"] == setup and s["seed"] == 0 and s["preset"] == "fast"
    assert s["duration_s"] == pytest.approx(3.0)
    assert s["controllers"] == dict(zip(AGENTS, kinds))
    assert 0.0 <= s["upright_fraction"] <= 1.0
    assert s["real_time_factor"] == pytest.approx(3.0 / s["wall_s"])
    for key in ("reward_per_s_first_300s", "reward_per_s_whole_run"):
        assert len(s[key]["per_agent"]) == 2

    # trajectory.npz: 60 steps, 61 states
    with np.load(run.dir / "trajectory.npz") as z:
        phi, omega, controls, rewards = z["phi"], z["omega"], z["controls"], z["rewards"]
        assert list(z["agents"]) == list(AGENTS)
    assert phi.shape == omega.shape == (61,)
    assert controls.shape == rewards.shape == (60, 2)
    assert np.all(np.abs(controls) <= c.env.control_limit + 1e-6)
    assert np.all(rewards <= 0)  # every reward is a sum of negative terms
    # the summary is the metrics of the saved trajectory
    assert s["reward_per_s_whole_run"]["per_agent"] == pytest.approx(rewards.sum(0) / 3.0)
    assert s["reward_per_s_whole_run"]["mean"] == pytest.approx(rewards.sum(0).mean() / 3.0)
    assert s["reward_per_s_whole_run"]["team"] == pytest.approx(rewards.sum() / 3.0)
    assert s["reward_per_s_first_300s"] == s["reward_per_s_whole_run"]
    assert s["upright_fraction"] == pytest.approx(metrics.upright_fraction(phi))
    assert s["first_swing_up_time_s"] == metrics.first_swing_up_time(phi, 0.05)

    # metrics.csv: one row per real second, the columns train.py documents
    expected_columns = [
        "time_s",
        "phi",
        "omega",
        *[f"u_{a}" for a in AGENTS],
        *[f"reward_{a}" for a in AGENTS],
        "reward_mean",
        "reward_team",
        "upright",
        *[f"{a}/{m}" for a, kind in zip(AGENTS, kinds) for m in CONTROLLER_METRICS[kind]],
        *WALL_CLOCK_COLUMNS,
    ]
    assert run.columns() == expected_columns
    rows = run.rows()
    assert [float(r["time_s"]) for r in rows] == pytest.approx([1.0, 2.0, 3.0])
    for n, r in enumerate(rows):
        k0, k1 = 20 * n, 20 * (n + 1)
        assert float(r["phi"]) == pytest.approx(phi[k1])
        assert float(r["omega"]) == pytest.approx(omega[k1])
        for i, a in enumerate(AGENTS):
            assert float(r[f"u_{a}"]) == pytest.approx(controls[k0:k1, i].mean())
            assert float(r[f"reward_{a}"]) == pytest.approx(rewards[k0:k1, i].sum())
        assert float(r["reward_team"]) == pytest.approx(rewards[k0:k1].sum())
        assert 0.0 <= float(r["upright"]) <= 1.0
        assert float(r["wall_s"]) > 0 and float(r["rtf"]) > 0
    updates = [float(r[f"{AGENTS[0]}/updates"]) for r in rows]
    assert updates[-1] > 0, "the learner never updated in 3 s"

    # the figure, the GIF of the last 10 s (here the whole 3 s: states 0..60, every 2nd)
    with Image.open(run.dir / "trajectory.png") as im:
        assert im.format == "PNG"
    with Image.open(run.dir / "rollout.gif") as im:
        assert im.format == "GIF" and im.n_frames == 31

    # weights.pt: one state dict per agent that loads into freshly built controllers
    weights = torch.load(run.dir / "weights.pt", weights_only=True)
    assert sorted(weights) == list(AGENTS)
    env = build_env(c)
    controllers = build_controllers(c, env)
    for a in AGENTS:
        controllers[a].load_state_dict(weights[a])


def test_pal_diff_reward_value_analysis(runs):
    run = runs["pal_diff_reward"].ok()
    va = json.loads((run.dir / "value_analysis.json").read_text())
    assert va == run.summary["value_analysis"]
    numbers = [k for k in va if k.startswith("V1_")] + ["phi_opt", "settled_angle"]
    assert len(numbers) == 8
    for k in numbers:
        assert isinstance(va[k], float) and math.isfinite(va[k]), (k, va[k])
    for name in ("phi_opt", "settled"):
        assert va[f"V1_plus_minus_minus_{name}"] == pytest.approx(
            va[f"V1_plus_{name}"] - va[f"V1_minus_{name}"]
        )
    assert "diff_goal_positive" in va["phi_opt_definition"] and "paper" in va["phi_opt_definition"]
    # phi_opt solves the first-order condition of agent 2's reward under the paper dynamics
    # (holding control -1.5 g / l sin(phi), gain 1): 2 (pi/4 - phi) = 0.2 * 15^2 sin cos
    phi = va["phi_opt"]
    assert 0 < phi < math.pi / 4
    assert 2 * (math.pi / 4 - phi) == pytest.approx(
        0.2 * 15**2 * math.sin(phi) * math.cos(phi), abs=2e-3
    )
    # the settled angle is the median |phi| of the run (shorter than the 60 s window)
    with np.load(run.dir / "trajectory.npz") as z:
        assert va["settled_angle"] == pytest.approx(float(np.median(np.abs(z["phi"]))))
    # the V1 values are those of the saved critic
    c = _load_config(run.dir)
    env = build_env(c)
    agent_1 = build_controllers(c, env)[AGENTS[0]]
    agent_1.load_state_dict(torch.load(run.dir / "weights.pt", weights_only=True)[AGENTS[0]])
    for name, angle in (("phi_opt", va["phi_opt"]), ("settled", va["settled_angle"])):
        v = agent_1.state_value(torch.tensor([[-angle, 0.0], [angle, 0.0]]), c.metrics.value_grid)
        assert v.tolist() == pytest.approx(
            [va[f"V1_minus_{name}"], va[f"V1_plus_{name}"]], abs=1e-5
        )


# ----- wandb, multirun, determinism ----------------------------------------------------------
def test_default_logger_writes_a_wandb_offline_run(runs):
    run = runs["wandb"].ok()
    assert "wandb logging" not in run.proc.stderr, run.proc.stderr  # no "disabled" / "failed"
    offline = list((run.dir / "wandb").glob("offline-run-*"))
    assert len(offline) == 1, list((run.dir / "wandb").iterdir())
    assert list(offline[0].glob("run-*.wandb")), "no wandb log file in the offline run"
    assert (run.dir / "summary.json").exists() and len(run.rows()) == 2


def test_multirun_writes_one_job_dir_per_seed(runs):
    run = runs["multirun"].ok()
    jobs = sorted(p for p in run.dir.iterdir() if p.is_dir())
    assert [p.name for p in jobs] == ["0_baseline_seed0", "1_baseline_seed1"]
    summaries = [json.loads((p / "summary.json").read_text()) for p in jobs]
    assert [s["seed"] for s in summaries] == [0, 1]
    assert all(
        s["setup"] == "baseline" and s["duration_s"] == pytest.approx(2.0) for s in summaries
    )
    assert [_load_config(p).seed for p in jobs] == [0, 1]
    for s in summaries:
        _check_summary_finite(s)
    assert summaries[0]["reward_per_s_whole_run"] != summaries[1]["reward_per_s_whole_run"]


def _without_wall_clock(run: Run) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in run.rows()]


def test_same_seed_same_run_other_seed_other_run(runs):
    first, again, other = (runs[k].ok() for k in ("pal", "pal_again", "pal_seed1"))
    assert set(WALL_CLOCK_COLUMNS) <= set(first.columns())
    assert _without_wall_clock(first) == _without_wall_clock(again)
    with np.load(first.dir / "trajectory.npz") as a, np.load(again.dir / "trajectory.npz") as b:
        for key in ("phi", "omega", "controls", "rewards"):
            np.testing.assert_array_equal(a[key], b[key])
    rows, other_rows = _without_wall_clock(first), _without_wall_clock(other)
    assert len(rows) == len(other_rows) == 3
    assert [r["phi"] for r in rows] != [r["phi"] for r in other_rows]
    assert [r["agent_0/loss_value"] for r in rows] != [r["agent_0/loss_value"] for r in other_rows]


# ----- bad configs: non-zero exit and a readable message -------------------------------------
def _failed(run: Run) -> str:
    assert run.proc.returncode != 0, run.proc.stdout
    assert "Traceback" not in run.proc.stderr, run.proc.stderr
    assert not (run.dir / "summary.json").exists()
    return run.proc.stderr


def test_unknown_setup_fails_readably(runs):
    err = _failed(runs["bad_setup"])
    assert "Could not find 'setup/nope'" in err
    assert "pal_diff_reward" in err  # lists the available setups


def test_wrong_type_fails_readably(runs):
    err = _failed(runs["bad_type"])
    assert "reality.duration_s" in err and "abc" in err


def test_negative_duration_fails_readably(runs):
    run = runs["bad_value"]
    err = _failed(run)
    assert "config error" in err and "reality.duration_s" in err and "-5" in err


# ----- the paper preset ----------------------------------------------------------------------
def test_paper_preset_runs(runs):
    run = runs["paper"].ok()
    s = run.summary
    _check_summary_finite(s)
    assert s["preset"] == "paper" and s["setup"] == "pal" and s["duration_s"] == pytest.approx(1.0)
    c = _load_config(run.dir)
    assert c.ddpg.actor_cells == [16, 16, 16] and c.imagination.n_envs == 1
    assert c.imagination.steps_per_round == 20
    rows = run.rows()
    assert len(rows) == 1 and float(rows[0]["agent_0/updates"]) > 0
