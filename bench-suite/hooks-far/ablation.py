#!/usr/bin/env python3
"""Issue 19's ablation table: for each option of run.sh, the hooks-far success rate of each
seed run so far (over the 300 episodes), its mean ± SE, and the mean over the last 50
episodes, from the run files run.sh copies to bench-suite/results-hooks-far/OPTION/.

    python3 bench-suite/hooks-far/ablation.py spec her terminal keepnodes keep2 ...
"""
import json
import pathlib
import statistics
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1] / "results-hooks-far"


def mean_se(values):
    se = statistics.stdev(values) / len(values) ** 0.5 if len(values) > 1 else float("nan")
    return f"{statistics.mean(values):.3f} ± {se:.3f}"


def main():
    print("| option | seeds | success per seed (0, 1, ...) | mean ± SE | last 50 episodes |")
    print("|---|---|---|---|---|")
    for option in sys.argv[1:]:
        rates, last = [], []
        for seed in range(10):
            run = ROOT / option / f"seed{seed}"
            if not (run / "summary.json").is_file():
                continue
            rates.append(json.loads((run / "summary.json").read_text())["success_rate"])
            rows = (run / "episodes.csv").read_text().split()[1:]
            last.append(sum(int(r.split(",")[1]) for r in rows[-50:]) / 50)
        if not rates:
            print(f"| {option} | 0 | | | |")
            continue
        per_seed = ", ".join(f"{r:.3f}" for r in rates)
        print(f"| {option} | {len(rates)} | {per_seed} | {mean_se(rates)} | {mean_se(last)} |")


if __name__ == "__main__":
    main()
