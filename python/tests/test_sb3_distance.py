"""hgb.distance.from_sb3: an SB3 goal agent's critic as steps to go, and hgb.Memory on it."""

import math

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3 import SAC, TD3, HerReplayBuffer

import hgb
from hgb.distance import from_sb3, steps_from_q


def test_steps_from_q_by_hand():
    g = 0.9
    # -1 per step: d steps to go is Q = -(1 - g^d) / (1 - g)
    q = [-(1 - g**d) / (1 - g) for d in (0, 1, 3)]
    np.testing.assert_allclose(steps_from_q(q, g, "minus-one", 50), [0, 1, 3], atol=1e-4)
    # 0 per step, 1 at every step at the goal (SB3's HER critic): Q = g^d / (1 - g)
    q = [g**d / (1 - g) for d in (0, 1, 3)]
    np.testing.assert_allclose(steps_from_q(q, g, "zero-one", 50), [0, 1, 3], atol=1e-4)
    # beyond the clip, and Q out of its range (a critic's overshoot) stays in [0, max]
    np.testing.assert_allclose(steps_from_q([15.0, 1e-9, -3.0], g, "zero-one", 20), [0, 20, 20])
    np.testing.assert_allclose(steps_from_q([0.5, -1e9], g, "minus-one", 20), [0, 20])
    with pytest.raises(ValueError, match="reward"):
        steps_from_q([0.0], g, "dense", 20)


def maze():
    import gymnasium_robotics

    gymnasium.register_envs(gymnasium_robotics)
    return gymnasium.make("PointMaze_UMaze-v3", continuing_task=False)


def model(algo, env):
    her = dict(replay_buffer_class=HerReplayBuffer, learning_starts=10**6,
               replay_buffer_kwargs=dict(goal_selection_strategy="future", n_sampled_goal=4))
    torch.manual_seed(0)
    return algo("MultiInputPolicy", env, seed=0, gamma=0.95, **her)


@pytest.mark.parametrize("algo", [SAC, TD3])
def test_the_distance_is_the_pessimistic_critic_at_the_actors_action(algo):
    env = maze()
    m = model(algo, env)
    d = from_sb3(m)  # PointMaze pays 1 at the goal, 0 elsewhere: asked of its compute_reward
    rng = np.random.default_rng(0)
    a = rng.normal(size=(7, 6)).astype(np.float32)  # achieved_goal (2) then observation (4)
    b = rng.normal(size=(7, 6)).astype(np.float32)
    got = d(a, b)
    obs = {"observation": torch.as_tensor(a[:, 2:]), "achieved_goal": torch.as_tensor(a[:, :2]),
           "desired_goal": torch.as_tensor(b[:, :2])}
    with torch.no_grad():
        act = m.policy._predict(obs, deterministic=True)
        q = torch.min(*m.critic(obs, act)).numpy().ravel()
    assert got.shape == (7,) and got.dtype == np.float32
    np.testing.assert_allclose(got, steps_from_q(q, 0.95, "zero-one", 300), rtol=1e-5)
    # the limit is the env's own step limit
    assert got.max() <= 300
    with pytest.raises(ValueError, match=r"\[n, 6\]"):
        d(a[:, :4], b[:, :4])


def test_the_reward_convention_is_asked_of_the_env():
    from hgb.distance import _reward_convention

    assert _reward_convention(model(SAC, maze()).get_env()) == "zero-one"
    point = model(SAC, hgb.PointEnv("empty-mid", seed=0))
    assert _reward_convention(point.get_env()) == "minus-one"
    saved = from_sb3(point, reward="minus-one")
    same = from_sb3(point)
    x = np.zeros((3, 4), dtype=np.float32)
    np.testing.assert_array_equal(saved(x, x + 1), same(x, x + 1))


def test_a_memory_over_an_sb3_critic_plans_and_saves(tmp_path):
    env = maze()
    m = model(SAC, env)
    memory = hgb.Memory(from_sb3(m), env="PointMaze_UMaze-v3")
    obs, _ = env.reset(seed=0)
    states = []
    for _ in range(200):
        obs, *_ = env.step(env.action_space.sample())
        states.append(hgb.node_of(obs))
    memory.rebuild(np.array(states))
    assert len(memory) >= 1
    memory.save(tmp_path / "graph.json")
    again = hgb.Memory.load(tmp_path / "graph.json", from_sb3(m))
    assert again.to_json() == memory.to_json() and again.kind == "critic"
    assert math.isfinite(float(memory.graph.weights.sum()))
