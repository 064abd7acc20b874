#!/usr/bin/env python3
"""Issue 19's preset table: HGB-DDPG with presets/hgb-plus.toml beside the SPEC-default
HGB-DDPG and the thesis, in-distribution, native, per variant: success over each run's 300
episodes (mean ± SE over seeds), the last 50 episodes', and the preset minus the default
paired by seed.

The default's runs are the results suite's (results/jobs/native/indist/VARIANT/hgb); the
preset's are `hgb-bench results --config presets/hgb-plus.toml` (results-hgb-plus/jobs/...),
and for hooks-far the plus4 runs of run.sh (results-hooks-far/plus4: the same config, with a
snapshot per episode, which changes no number). The thesis's numbers are those the results
report carries (reports/results/report.json).

    python3 bench-suite/hooks-far/preset_table.py
"""
import json
import pathlib

from ablation import mean_se  # the same cell format as the ablation table

BENCH = pathlib.Path(__file__).resolve().parents[1]
VARIANTS = [f"{w}-{d}" for w in ("empty", "oneline", "hooks") for d in ("close", "mid", "far")]


def run_dir(kind, variant, seed):
    if kind == "preset" and variant == "hooks-far":
        return BENCH / "results-hooks-far" / "plus4" / f"seed{seed}"
    root = "results" if kind == "default" else "results-hgb-plus"
    return BENCH / root / "jobs" / "native" / "indist" / variant / "hgb" / f"seed{seed}"


def runs(kind, variant):
    """seed -> (success over the run, success over its last 50 episodes)"""
    out = {}
    for seed in range(10):
        d = run_dir(kind, variant, seed)
        if not (d / "summary.json").is_file():
            continue
        rows = (d / "episodes.csv").read_text().split()
        column = rows[0].split(",").index("success")
        last = [int(r.split(",")[column]) for r in rows[1:]][-50:]
        out[seed] = (json.loads((d / "summary.json").read_text())["success_rate"], sum(last) / 50)
    return out


def cell(values):
    return mean_se(values) if values else "—"


def main():
    report = json.loads((BENCH / "reports" / "results" / "report.json").read_text())
    thesis = {
        g["env"]: (g["thesis_mean"], g["thesis_sem"])
        for g in report["groups"]
        if g["protocol"] == "indist" and g["agent"] == "hgb" and g["thesis_mean"] is not None
    }
    print(
        "| variant | thesis | SPEC default | preset | preset − default (paired) "
        "| default, last 50 | preset, last 50 |"
    )
    print("|---|---|---|---|---|---|---|")
    for v in VARIANTS:
        default, preset = runs("default", v), runs("preset", v)
        both = sorted(set(default) & set(preset))
        diff = [preset[s][0] - default[s][0] for s in both]
        t = thesis.get(v)
        print(
            f"| {v} | {t[0]:.2f} ± {t[1]:.2f} | {cell([r for r, _ in default.values()])} "
            f"(n = {len(default)}) | {cell([r for r, _ in preset.values()])} "
            f"(n = {len(preset)}) | {cell(diff)} (n = {len(diff)}) "
            f"| {cell([l for _, l in default.values()])} "
            f"| {cell([l for _, l in preset.values()])} |"
        )


if __name__ == "__main__":
    main()
