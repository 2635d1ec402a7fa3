"""Aggregate run directories into a table and learning curves: ``python -m experiments.report DIR``.

Finds every ``summary.json`` under the given directories (a multirun sweep, or
several single runs), groups runs by setup and preset, and prints a markdown
table: seeds, first swing-up time per seed and its mean, reward per second over
the first 300 s and the whole run (agent mean), upright fraction and real-time
factor. ``--plot FILE`` also draws each group's reward per second over real
time (median over seeds, thin lines per seed) from the runs' ``metrics.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf


def load_runs(roots: list[Path]) -> list[dict]:
    runs = []
    for root in roots:
        for path in sorted(root.rglob("summary.json")):
            summary = json.loads(path.read_text())
            summary["_dir"] = path.parent
            config = path.parent / "config.yaml"
            if "dynamics" not in summary and config.exists():  # summaries before it was recorded
                summary["dynamics"] = OmegaConf.load(config).env.dynamics
            runs.append(summary)
    return runs


def _group(runs: list[dict]) -> dict[tuple[str, str, str], list[dict]]:
    """Runs of the same setup, preset (and dynamics) and controller kinds; seeds vary within."""
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for r in runs:
        kinds = ",".join(r.get("controllers", {}).values())
        preset = r.get("preset", "?") + (f"/{r['dynamics']}" if "dynamics" in r else "")
        groups[(r.get("setup", "?"), preset, kinds)].append(r)
    return {k: sorted(v, key=lambda r: r["seed"]) for k, v in sorted(groups.items())}


def _fmt(t: float | None) -> str:
    return "never" if t is None else f"{t:.1f}"


def table(runs: list[dict]) -> str:
    lines = [
        "| setup | preset | controllers | seeds | first swing-up (s) per seed | mean | reward/s first 300 s "
        "| reward/s whole run | upright | real-time factor |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (setup, preset, kinds), group in _group(runs).items():
        swings = [r["first_swing_up_time_s"] for r in group]
        durations = [r["duration_s"] for r in group]
        filled = [d if s is None else s for s, d in zip(swings, durations, strict=True)]
        never = sum(s is None for s in swings)
        mean = f"{np.mean(filled):.1f}" + (
            f" ({never} never: counted as run length)" if never else ""
        )
        early_key = next((k for k in group[0] if k.startswith("reward_per_s_first")), None)
        early = np.mean([r[early_key]["mean"] for r in group]) if early_key else float("nan")
        whole = np.mean([r["reward_per_s_whole_run"]["mean"] for r in group])
        upright = np.mean([r["upright_fraction"] for r in group])
        rtf = np.mean([r["real_time_factor"] for r in group])
        lines.append(
            f"| {setup} | {preset} | {kinds} | {','.join(str(r['seed']) for r in group)} | "
            f"{', '.join(_fmt(s) for s in swings)} | {mean} | {early:.2f} | {whole:.2f} | "
            f"{upright:.2f} | {rtf:.2f} |"
        )
    return "\n".join(lines)


def value_table(runs: list[dict]) -> str:
    """V_1 at +-phi_opt and the settled angle, for runs that wrote a value analysis."""
    lines = [
        "| setup | preset | controllers | seed | phi_opt | V1(-phi_opt) | V1(+phi_opt) "
        "| settled angle |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (setup, preset, kinds), group in _group(runs).items():
        for r in group:
            va = r.get("value_analysis")
            if va:
                lines.append(
                    f"| {setup} | {preset} | {kinds} | {r['seed']} | {va['phi_opt']:.3f} | "
                    f"{va['V1_minus_phi_opt']:.2f} | {va['V1_plus_phi_opt']:.2f} | "
                    f"{va.get('settled_side', '')}{va['settled_angle']:.3f} |"
                )
    return "\n".join(lines) if len(lines) > 2 else ""


def plot(runs: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    for i, ((setup, preset, kinds), group) in enumerate(_group(runs).items()):
        curves = []
        for r in group:
            with open(r["_dir"] / "metrics.csv") as f:
                rows = list(csv.DictReader(f))
            t = np.array([float(x["time_s"]) for x in rows])
            curves.append(np.array([float(x["reward_mean"]) for x in rows]))
            ax.plot(t, curves[-1], color=f"C{i}", lw=0.4, alpha=0.35)
        n = min(len(c) for c in curves)
        ax.plot(
            t[:n],
            np.median([c[:n] for c in curves], axis=0),
            color=f"C{i}",
            lw=1.6,
            label=f"{setup} [{kinds}] ({preset}, median of {len(group)} seeds)",
        )
    ax.set_yscale("symlog", linthresh=10)
    ax.set_xlabel("real time [s]")
    ax.set_ylabel("reward per second (agent mean)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="run or sweep directories")
    parser.add_argument("--plot", type=Path, default=None, help="write learning curves here")
    args = parser.parse_args()
    runs = load_runs(args.dirs)
    if not runs:
        raise SystemExit(f"no summary.json under {[str(d) for d in args.dirs]}")
    print(table(runs))
    values = value_table(runs)
    if values:
        print("\n" + values)
    if args.plot:
        print(f"learning curves: {plot(runs, args.plot)}")


if __name__ == "__main__":
    main()
