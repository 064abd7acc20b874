"""hgb.train and hgb.load: the run's files, its agent, its plans and its TensorBoard log."""

import csv
import heapq
import os
import pathlib
import subprocess

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import hgb
from conftest import SMALL


def episodes(run_dir):
    with open(pathlib.Path(run_dir) / "episodes.csv") as f:
        return list(csv.DictReader(f))


def test_a_run_writes_its_files_and_summary(hgb_run):
    assert hgb_run.summary["agent"] == "hgb" and hgb_run.summary["env"] == "oneline-mid"
    assert hgb_run.summary["episodes"] == SMALL["episodes"]
    for name in ["config.toml", "episodes.csv", "summary.json", "graph.json", "actor.safetensors"]:
        assert (hgb_run.path / name).is_file(), name
    assert len(episodes(hgb_run.path)) == SMALL["episodes"]


def test_a_run_from_python_is_the_run_the_command_makes(hgb_run, tmp_path):
    """Same flags, same seed: the same episodes, bit for bit but the wall time."""
    binary = os.environ.get("HGB_BIN")
    assert binary, "set HGB_BIN to the hgb binary (scripts/test-python.sh does)"
    out = tmp_path / "cli"
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in SMALL.items()]
    subprocess.run(
        [binary, "train", "--agent", "hgb", "--env", "oneline-mid", "--quiet", "--out", out, *flags],
        check=True,
    )
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rows]
    assert strip(episodes(out)) == strip(episodes(hgb_run.path))
    assert (out / "actor.safetensors").read_bytes() == (hgb_run.path / "actor.safetensors").read_bytes()


def test_dotted_overrides_reach_the_config_and_bad_ones_are_value_errors(tmp_path):
    run = hgb.train(
        "hddpg", "empty-close", out=tmp_path / "r", collect_episodes=20, episodes=2,
        iterations=5, seed=1, **{"ddpg.gamma": 0.5, "ddpg.her": {"strategy": "future", "k": 2}},
    )
    config = (run.path / "config.toml").read_text()
    assert "gamma = 0.5" in config and 'strategy = "future"' in config and "k = 2" in config
    with pytest.raises(ValueError, match="ddpg.gamma"):
        hgb.train("hddpg", "empty-close", out=tmp_path / "bad", **{"ddpg.gamma": 7.0})
    with pytest.raises(ValueError, match="unknown agent `sac`"):
        hgb.train("sac", "empty-close", out=tmp_path / "bad")
    with pytest.raises(ValueError, match="already exists"):
        hgb.train("hddpg", "empty-close", out=run.path, episodes=2)
    assert not (tmp_path / "bad").exists()


def test_the_event_file_holds_every_episode_as_tensorboard_reads_it(hgb_run):
    (event_file,) = list(hgb_run.path.glob("events.out.tfevents.*"))
    acc = EventAccumulator(str(event_file))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert tags == {"episode/success", "episode/return", "episode/steps", "graph/nodes",
                    "graph/edges", "loss/critic", "loss/actor"}
    rows = episodes(hgb_run.path)
    for tag, column in [("episode/success", "success"), ("episode/return", "return"),
                        ("episode/steps", "steps"), ("graph/nodes", "graph_nodes"),
                        ("graph/edges", "graph_edges"), ("loss/critic", "critic_loss")]:
        logged = [(e.step, e.value) for e in acc.Scalars(tag)]
        expected = [(int(r["episode"]), float(r[column])) for r in rows]
        assert [s for s, _ in logged] == [s for s, _ in expected], tag
        np.testing.assert_allclose([v for _, v in logged], [v for _, v in expected], rtol=1e-6)
    times = [e.wall_time for e in acc.Scalars("episode/steps")]
    assert times == sorted(times)


def test_the_agent_acts_on_batches_and_single_states(hgb_run):
    agent = hgb.load(hgb_run.path)
    assert (agent.kind, agent.env, agent.distance_kind) == ("hgb", "oneline-mid", "true")
    obs = np.random.default_rng(0).uniform(0, 10, (7, 2)).astype(np.float32)
    goals = obs[::-1].copy()
    actions = agent.act(obs, goals)
    assert actions.shape == (7, 2) and np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(agent.act(obs[3], goals[3]), actions[3])
    with pytest.raises(ValueError, match="7 observations and 2 goals"):
        agent.act(obs, goals[:2])
    with pytest.raises(ValueError, match="not finite"):
        agent.act(np.full((1, 2), np.nan), goals[:1])


def dijkstra(n, edges, weights, source):
    best = [np.inf] * n
    best[source] = 0.0
    heap = [(0.0, source)]
    out = [[] for _ in range(n)]
    for (a, b), w in zip(edges, weights):
        out[a].append((b, w))
    while heap:
        d, u = heapq.heappop(heap)
        if d > best[u]:
            continue
        for v, w in out[u]:
            if d + w < best[v]:
                best[v] = d + w
                heapq.heappush(heap, (best[v], v))
    return best


def test_a_plan_is_a_shortest_path_of_the_graph(hgb_run):
    agent = hgb.load(hgb_run.path)
    g = agent.graph
    n = len(g.nodes)
    assert g.nodes.shape == (n, 2) and g.edges.shape == (len(g.weights), 2) and n > 10
    # the true distance weighs each edge by its length
    lengths = np.linalg.norm(g.nodes[g.edges[:, 0]] - g.nodes[g.edges[:, 1]], axis=1)
    np.testing.assert_allclose(g.weights, lengths, rtol=1e-5)
    np.testing.assert_allclose(agent.distance(g.nodes[g.edges[:, 0]], g.nodes[g.edges[:, 1]]),
                               lengths, rtol=1e-5)
    index = {tuple(s): i for i, s in enumerate(g.nodes)}
    weight = {(a, b): w for (a, b), w in zip(map(tuple, g.edges), g.weights)}
    start, goal = np.array([1.0, 1.0], np.float32), np.array([1.0, 9.0], np.float32)
    plan = agent.plan(start, goal)
    assert plan is not None and len(plan) >= 2
    path = [index[tuple(w)] for w in plan]
    length = sum(weight[(a, b)] for a, b in zip(path, path[1:]))
    assert length == pytest.approx(dijkstra(n, g.edges, g.weights, path[0])[path[-1]], rel=1e-5)
    # the first waypoint is the node nearest the start
    assert path[0] == int(np.argmin(np.linalg.norm(g.nodes - start, axis=1)))
    # nothing within reach of a goal outside the arena
    assert agent.plan(start, np.array([50.0, 50.0], np.float32)) is None


def test_an_hddpg_run_acts_but_has_no_graph(hddpg_run):
    agent = hgb.load(hddpg_run.path)
    assert agent.act(np.zeros(2), np.ones(2)).shape == (2,)
    with pytest.raises(ValueError, match="H-DDPG run: it has no graph"):
        agent.plan(np.zeros(2), np.ones(2))
    with pytest.raises(OSError, match="config.toml"):
        hgb.load(hddpg_run.path / "missing")


def test_a_pointenv_run_serves_its_live_view_and_the_run_is_the_same(tmp_path):
    import urllib.request

    pages = []

    def fetch(url):
        with urllib.request.urlopen(url, timeout=30) as page:
            pages.append((page.status, page.read().decode()))

    served = hgb.train("hgb", "oneline-mid", out=tmp_path / "served", **SMALL, serve=True,
                       on_serve=fetch)
    plain = hgb.train("hgb", "oneline-mid", out=tmp_path / "plain", **SMALL)
    [(status, page)] = pages
    assert status == 200 and '"name":"oneline-mid"' in page
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rows]
    assert strip(episodes(served.path)) == strip(episodes(plain.path))
    # only a loopback address, and an address at all
    with pytest.raises(ValueError, match="loopback"):
        hgb.train("hgb", "oneline-mid", out=tmp_path / "remote", **SMALL, serve="0.0.0.0:0")
    with pytest.raises(ValueError, match="not an address"):
        hgb.train("hgb", "oneline-mid", out=tmp_path / "bad", **SMALL, serve="here")
