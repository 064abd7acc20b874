#!/usr/bin/env python3
"""How runs of the same seed compare across backends, from a sweep's job directories.

The numbers behind `bench-suite/reports/results/README.md`'s "framework backends against
native" section (standard library only):

    python3 bench-suite/python/compare_seeds.py [JOBS]
        JOBS (default bench-suite/results/jobs): for every pair of backends, how many shared
        in-distribution jobs have identical episodes (success, return, steps, graph nodes and
        edges; the losses and wall time are left out) and at which episode the others first
        part; then, for each backend that is not a copy of another, how far its runs are from
        native's run of the same seed and from native's runs of the seeds it did not run.

    python3 bench-suite/python/compare_seeds.py JOBS --cell VARIANT/AGENT --with OTHER
        the success rate of each seed of one in-distribution cell on native (JOBS/native) and
        on OTHER (a backend's job directory, e.g.
        bench-suite/results-hooks-close-candle/jobs/candle), the two means, Student's t with
        pooled variance (as report.md's side-by-side table) and the correlation over seeds.
"""
import argparse
import csv
import itertools
import json
import pathlib
import statistics


def episodes(job):
    with open(job / "episodes.csv") as f:
        return [tuple(row[:6]) for row in csv.reader(f)][1:]


def success_rate(job):
    return json.loads((job / "summary.json").read_text())["success_rate"]


def indist_jobs(backend_dir):
    """Job paths relative to the backend directory: indist/VARIANT/AGENT/seedS."""
    return {p.parent.relative_to(backend_dir) for p in backend_dir.glob("indist/*/*/seed*/summary.json")}


def identical_pairs(root, backends):
    """Prints every pair's identical jobs; returns the backends that copy an earlier one."""
    copies = set()
    for a, b in itertools.combinations(backends, 2):
        shared = sorted(indist_jobs(root / a) & indist_jobs(root / b))
        if not shared:
            continue
        firsts = []
        for job in shared:
            x, y = episodes(root / a / job), episodes(root / b / job)
            if x != y:
                firsts.append(next(i for i, (u, v) in enumerate(zip(x, y)) if u != v))
        same = len(shared) - len(firsts)
        parted = f"median {statistics.median_low(firsts)}, min {min(firsts)}" if firsts else "none"
        print(f"{a} vs {b}: {len(shared)} shared jobs, {same} identical; the others first part at episode {parted}")
        if same == len(shared):
            copies.add(b)
    return copies


def seed_distances(root, backends, copies):
    native = root / "native"
    pooled_same, pooled_other = [], []
    for b in backends:
        if b == "native" or b in copies:
            continue
        same, other = [], []
        jobs = indist_jobs(root / b)
        for job in sorted(jobs):
            cell = job.parent
            rate = success_rate(root / b / job)
            run_seeds = {j.name for j in jobs if j.parent == cell}
            same.append(abs(rate - success_rate(native / job)))
            others = [success_rate(s) for s in sorted((native / cell).glob("seed*")) if s.name not in run_seeds]
            other.append(statistics.mean(abs(rate - o) for o in others))
        print(f"{b}: {len(same)} runs; mean |run - native, same seed| {statistics.mean(same):.3f}, "
              f"native's other seeds {statistics.mean(other):.3f}")
        pooled_same += same
        pooled_other += other
    print(f"all backends but native and copies ({', '.join(sorted(copies)) or 'none'}): {len(pooled_same)} runs; "
          f"same seed {statistics.mean(pooled_same):.3f}, other seeds {statistics.mean(pooled_other):.3f}")


def cell(root, cell_path, other):
    seeds = sorted((other / "indist" / cell_path).glob("seed*"), key=lambda p: int(p.name[4:]))
    ours = [success_rate(s) for s in seeds]
    native = [success_rate(root / "native" / "indist" / cell_path / s.name) for s in seeds]
    for s, n, o in zip(seeds, native, ours):
        print(f"{s.name}: native {n:.3f}, {other.name} {o:.3f}")
    n = len(seeds)
    pooled_sd = ((statistics.variance(native) + statistics.variance(ours)) / 2) ** 0.5
    t = (statistics.mean(ours) - statistics.mean(native)) / (pooled_sd * (2 / n) ** 0.5)
    print(f"mean: native {statistics.mean(native):.3f}, {other.name} {statistics.mean(ours):.3f}; "
          f"pooled t {t:+.2f}; correlation {statistics.correlation(native, ours):.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("jobs", nargs="?", default="bench-suite/results/jobs", type=pathlib.Path)
    parser.add_argument("--cell", help="VARIANT/AGENT, e.g. hooks-close/hddpg")
    parser.add_argument("--with", dest="other", type=pathlib.Path, help="a backend's job directory")
    args = parser.parse_args()
    if (args.cell is None) != (args.other is None):
        parser.error("--cell and --with go together")
    if args.cell:
        cell(args.jobs, args.cell, args.other)
        return
    backends = sorted(d.name for d in args.jobs.iterdir() if d.is_dir())
    seed_distances(args.jobs, backends, identical_pairs(args.jobs, backends))


if __name__ == "__main__":
    main()
