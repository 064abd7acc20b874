"""hgb.Memory and hgb.Planner: hgb's map and planner over a distance written in Python."""

import json

import numpy as np
import pytest

import hgb


def euclid(a, b):
    """The euclidean distance as PointEnv's true distance computes it: in float64, rounded
    once to float32 at the end."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return np.sqrt(((a - b) ** 2).sum(axis=1)).astype(np.float32)


def replay_states(variant, episodes, seed=0):
    """The states of `episodes` random episodes on `variant`, each episode's start then one
    per step, as a rebuild from hgb's replay buffer offers them."""
    env = hgb.PointEnv(variant, seed=seed)
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(episodes):
        obs, _ = env.reset()
        states.append(obs["achieved_goal"])
        while True:
            action = rng.uniform(-1, 1, 2).astype(np.float32) * env.action_space.high
            obs, _, terminated, truncated, _ = env.step(action)
            states.append(obs["achieved_goal"])
            if terminated or truncated:
                break
    return np.array(states, dtype=np.float32)


def test_a_python_euclidean_distance_makes_hgbs_true_graph_byte_for_byte(tmp_path):
    states = replay_states("hooks-mid", 40)
    mine = hgb.Memory(euclid, env="hooks-mid", kind="true")
    hgbs = hgb.Memory("true", env="hooks-mid", kind="true")
    mine.rebuild(states)
    hgbs.rebuild(states)
    assert len(mine) > 20 and len(mine.graph.weights) > 50
    assert mine.to_json() == hgbs.to_json()
    # saved, the files are the same bytes, and the command line's format
    a, b = mine.save(tmp_path / "mine.json"), hgbs.save(tmp_path / "hgbs.json")
    assert a.read_bytes() == b.read_bytes()
    assert json.loads(a.read_text())["distance"] == "true"
    # growing state by state is the same graph too (one call per candidate)
    calls = []

    def counted(x, y):
        calls.append(len(x))
        return euclid(x, y)

    grown = hgb.Memory(counted, env="hooks-mid", kind="true")
    grown.add(states[:300])
    hgbs = hgb.Memory("true", env="hooks-mid", kind="true")
    hgbs.add(states[:300])
    assert grown.to_json() == hgbs.to_json()
    # one call per state offered, of 2 N + 1 pairs for a graph of N nodes
    assert len(calls) == 300 and calls[0] == 1 and max(calls) <= 2 * len(grown) + 1


@pytest.mark.parametrize("answer", [
    lambda d: d.astype(np.float64),                 # another dtype
    lambda d: np.stack([d, d], axis=1)[:, 0],       # a strided view
    lambda d: d.tolist(),                           # not an array at all
], ids=["float64", "strided", "list"])
def test_an_answer_of_another_dtype_or_layout_is_read_as_the_same_numbers(answer):
    states = replay_states("hooks-mid", 10)
    plain = hgb.Memory(euclid, env="hooks-mid", kind="true")
    other = hgb.Memory(lambda a, b: answer(euclid(a, b)), env="hooks-mid", kind="true")
    plain.rebuild(states)
    other.rebuild(states)
    assert len(plain) > 10 and other.to_json() == plain.to_json()


HAND_BUILT = {
    "env": "empty-mid",
    "distance": "true",
    # A(0,0) B(1,1) C(2,1) D(3,0); A->B 1.5, B->C 1.0, C->D 1.5, A->D 5.0, B->D 2.0
    "nodes": [{"id": i, "state": s} for i, s in enumerate([[0, 0], [1, 1], [2, 1], [3, 0]])],
    "edges": [{"from": f, "to": t, "weight": w}
              for f, t, w in [(0, 1, 1.5), (1, 2, 1.0), (2, 3, 1.5), (0, 3, 5.0), (1, 3, 2.0)]],
}


def test_a_plan_on_a_hand_built_graph_is_the_hand_checked_path(tmp_path):
    path = tmp_path / "graph.json"
    path.write_text(json.dumps(HAND_BUILT))
    memory = hgb.Memory.load(path, euclid)
    assert (memory.env, memory.kind) == ("empty-mid", "true")
    # A, B, D (3.5) beats A, D (5.0) and A, B, C, D (4.0)
    assert memory.plan([0.3, 0.0], [3.0, 0.2]) == [0, 1, 3]
    memory.failed(1, 3)
    assert memory.plan([0.3, 0.0], [3.0, 0.2]) == [0, 1, 2, 3]
    assert memory.plan([0.0, 5.0], [3.0, 0.0]) is None  # no node near the start
    np.testing.assert_array_equal(memory.state(2), [2.0, 1.0])


def line_memory(**options):
    states = np.array([[x, 0.0] for x in range(5)], dtype=np.float32)
    memory = hgb.Memory(euclid, kind="true", max_distance=1.5, **options)
    memory.rebuild(states)
    return memory, states


def edges(memory):
    return sorted(map(tuple, memory.graph.edges.tolist()))


def test_cleanup_removes_exactly_the_reported_edge_and_keeps_its_veto_through_a_rebuild():
    every = sorted([(i, i + 1) for i in range(4)] + [(i + 1, i) for i in range(4)])
    for keep in (0, 1):
        memory, states = line_memory(keep_removed_after=keep)
        assert edges(memory) == every
        assert memory.failed(1, 2) == [(1, 2), (2, 1)]
        left = [e for e in every if e not in ((1, 2), (2, 1))]
        assert edges(memory) == left
        memory.rebuild(states)
        assert edges(memory) == (every if keep == 0 else left), f"keep_removed_after={keep}"


@pytest.mark.parametrize("bad, says", [
    (lambda a, b: np.ones((len(a), 1)), "shape"),
    (lambda a, b: np.full(len(a), np.nan), "NaN"),
    (lambda a, b: -np.ones(len(a)), ">= 0"),
    (lambda a, b: 1 / 0, "ZeroDivisionError"),
    (lambda a, b: "far", "not numbers"),
])
def test_a_distance_that_answers_nonsense_is_refused_and_the_memory_is_left_as_it_was(bad, says):
    memory, states = line_memory(keep_removed_after=1)
    before = memory.to_json()
    text = memory.to_json()
    broken = hgb.Memory._of(hgb._hgb.Memory.from_json(bad, text, {"keep_removed_after": 1,
                                                                  "max_distance": 1.5}))
    for call in (lambda: broken.add([[0.5, 3.0], [1.5, 3.0]]),
                 lambda: broken.add([0.5, 3.0]),
                 lambda: broken.rebuild(states),
                 lambda: broken.plan([0.0, 0.0], [4.0, 0.0]),
                 lambda: broken.failed(1, 2)):
        with pytest.raises(ValueError, match=says) as e:
            call()
        assert "distance" in str(e.value)
        assert broken.to_json() == before
    if says == "ZeroDivisionError":
        assert isinstance(e.value.__cause__, ZeroDivisionError)


def test_options_are_checked_by_name_and_range():
    with pytest.raises(ValueError, match="unknown option `tua`"):
        hgb.Memory(euclid, tua=0.4)
    with pytest.raises(ValueError, match="max_tries"):
        hgb.Memory(euclid, max_tries=0)
    with pytest.raises(ValueError, match="kind"):
        hgb.Memory(euclid, kind="oracle")
    assert hgb.Memory(euclid).options["tau"] == 1.0  # the critic kind's default
    assert hgb.Memory(euclid, kind="true").options["tau"] == pytest.approx(0.4)


def greedy(observation, goal):
    """Straight at the goal at full speed: stopped by any wall in the way."""
    step = np.asarray(goal, dtype=np.float64) - observation["achieved_goal"]
    return np.clip(step, -1.0, 1.0).astype(np.float32)


def success(policy, env, episodes, reset=lambda: None):
    wins = 0
    for _ in range(episodes):
        obs, _ = env.reset()
        reset()
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                wins += terminated
                break
    return wins / episodes


def test_a_planner_takes_a_greedy_policy_around_a_wall_in_a_plain_gymnasium_loop():
    env = hgb.PointEnv("oneline-far", seed=3)
    grid = np.array([[x, y] for x in np.arange(0.25, 10, 0.5) for y in np.arange(0.25, 10, 0.5)],
                    dtype=np.float32)
    memory = hgb.Memory(euclid, env="oneline-far", kind="true")
    memory.rebuild(grid)
    planner = hgb.Planner(greedy, memory, node=lambda o: o["achieved_goal"],
                          goal_node=lambda o: o["desired_goal"])
    alone = success(lambda o: greedy(o, o["desired_goal"]), env, 20)
    env.reset(seed=3)
    planned = success(planner, env, 60, planner.reset)
    print(f"greedy alone {alone}, with the planner {planned}")
    assert planned > alone + 0.3
    assert planner.log["plans"] >= 1
