#!/usr/bin/env python3
"""What offering a state to an ``hgb.Memory`` of 1,000 nodes costs, and how much of it is
hgb's own (issue 42's speed goal: at most 10% of the distance call's time).

    python bench-suite/python/memory_speed.py [--nodes 1000] [--candidates 100] [--repeats 5]
        [--distances true,numpy,torch-mlp]

The memory is a grid of ``--nodes`` states in the plane, 0.5 apart, so that every one is a
node (``kind="true"``: tau 0.4). Each candidate is a uniform random point in the grid's
bounds, offered with ``memory.add``, then taken out again by reloading the saved memory every
``--candidates`` offers (the reload is not timed; neither is the first offer after it, which
computes the node-to-node table). Under the euclidean distance every candidate is redundant
(within 0.354 of a grid node), so the memory stays at 1,000 nodes; under the untrained MLP
too (measured: 100 offers, 1,000 nodes after them). The candidates are drawn before the
timed loop.
Per offer: the whole ``add`` and the time inside the distance callable; hgb's own cost is the
difference (the arrays built for the call, the two-way-consistency test, the graph's edges).

Distances, each on one thread: ``true`` (PointEnv's own euclidean distance, computed in Rust:
the offer with no Python call at all, hgb's own cost alone), ``numpy`` (the same distance in
numpy, float64 as PointEnv's), ``torch-mlp`` (an MLP 4 -> 64 -> 64 -> 1 with a softplus out,
untrained, in float32 under ``torch.no_grad``); ``numpy-flat`` (asked for by name: 0.65 +
0.01 x euclidean, as nearly constant as the MLP's, to test whether such a distance costs
hgb's loop more). Prints one line per distance: the median over
repeats of the mean per offer, in microseconds, and hgb's share.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import hgb


def numpy_distance():
    def d(a, b):
        a, b = a.astype(np.float64), b.astype(np.float64)
        return np.sqrt(((a - b) ** 2).sum(axis=1)).astype(np.float32)

    return d


def flat_distance():
    """As flat as the untrained MLP's (0.65-0.69): 0.65 + 0.01 x euclidean, in numpy."""
    d = numpy_distance()

    def flat(a, b):
        return (0.65 + 0.01 * d(a, b)).astype(np.float32)

    return flat


def torch_distance():
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(4, 64), torch.nn.ReLU(), torch.nn.Linear(64, 64),
                              torch.nn.ReLU(), torch.nn.Linear(64, 1), torch.nn.Softplus())

    def d(a, b):
        with torch.no_grad():
            x = torch.from_numpy(np.concatenate([a, b], axis=1))
            return net(x).squeeze(1).numpy()

    return d


def measure(name, distance, nodes, candidates, repeats, tmp):
    side = int(np.ceil(np.sqrt(nodes)))
    grid = np.array([[0.5 * (i % side), 0.5 * (i // side)] for i in range(nodes)], np.float32)
    base = hgb.Memory(numpy_distance(), env="empty-far", kind="true")
    base.rebuild(grid)
    assert len(base) == nodes, len(base)
    base.save(tmp)
    inside = [0.0]

    def timed(a, b):
        t = time.perf_counter()
        out = distance(a, b)
        inside[0] += time.perf_counter() - t
        return out

    rng = np.random.default_rng(0)
    high = grid.max(axis=0)
    totals, calls = [], []
    for _ in range(repeats):
        memory = hgb.Memory.load(tmp, distance if distance == "true" else timed)
        memory.add(rng.uniform(0, high).astype(np.float32))  # the table: not timed
        offered = rng.uniform(0, high, size=(candidates, 2)).astype(np.float32)
        inside[0] = 0.0
        t = time.perf_counter()
        for state in offered:
            memory.add(state)
        totals.append((time.perf_counter() - t) / candidates)
        calls.append(inside[0] / candidates)
    total, call = statistics.median(totals), statistics.median(calls)
    own = total - call
    if distance == "true":
        print(f"{name:10s} nodes {nodes}: add {total * 1e6:8.1f} us, all of it hgb's (in Rust)")
        return
    print(f"{name:10s} nodes {nodes}: add {total * 1e6:8.1f} us, distance call {call * 1e6:8.1f} us, "
          f"hgb's own {own * 1e6:7.1f} us = {100 * own / call:5.1f}% of the call's")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nodes", type=int, default=1000)
    ap.add_argument("--candidates", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--distances", default="true,numpy,torch-mlp",
                    help="comma-separated, of true, numpy, numpy-flat, torch-mlp")
    a = ap.parse_args()
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        made = {"true": lambda: "true", "numpy": numpy_distance, "numpy-flat": flat_distance,
                "torch-mlp": torch_distance}
        for name in a.distances.split(","):
            measure(name, made[name](), a.nodes, a.candidates, a.repeats, f"{tmp}/graph.json")


if __name__ == "__main__":
    main()
