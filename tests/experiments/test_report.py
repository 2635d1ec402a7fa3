"""experiments.report groups runs by setup, preset and controllers, and summarises seeds."""

import csv
import json

from experiments.report import load_runs, plot, table


def _write_run(path, setup, seed, swing, reward, kinds=("pal", "pal")):
    path.mkdir(parents=True)
    summary = {
        "setup": setup,
        "preset": "fast",
        "seed": seed,
        "duration_s": 60.0,
        "controllers": {f"agent_{i}": k for i, k in enumerate(kinds)},
        "first_swing_up_time_s": swing,
        "reward_per_s_first_300s": {"mean": reward},
        "reward_per_s_whole_run": {"mean": reward},
        "upright_fraction": 0.5,
        "real_time_factor": 1.5,
    }
    (path / "summary.json").write_text(json.dumps(summary))
    with open(path / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["time_s", "reward_mean"])
        w.writeheader()
        for t in range(1, 4):
            w.writerow({"time_s": t, "reward_mean": reward * t})


def test_table_groups_and_averages(tmp_path):
    _write_run(tmp_path / "a", "pal", 0, 20.0, -30.0)
    _write_run(tmp_path / "b", "pal", 1, 30.0, -50.0)
    _write_run(tmp_path / "c", "oblivious", 0, None, -100.0, kinds=("oblivious", "oblivious"))
    runs = load_runs([tmp_path])
    text = table(runs)
    rows = {line.split("|")[1].strip(): line for line in text.splitlines()[2:]}
    assert set(rows) == {"pal", "oblivious"}
    assert "| 0,1 | 20.0, 30.0 | 25.0 | -40.00 |" in rows["pal"]
    assert "never" in rows["oblivious"] and "60.0 (1 never" in rows["oblivious"]
    out = plot(runs, tmp_path / "curves.png")
    assert out.exists() and out.stat().st_size > 1000
