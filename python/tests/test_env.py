"""hgb.PointEnv as Gymnasium and Stable-Baselines3's HER see it."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hgb


@pytest.mark.parametrize("variant", hgb.variants())
def test_every_variant_passes_gymnasiums_checker_without_a_warning(variant):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make(f"hgb/PointEnv-{variant}-v0")
        check_env(env.unwrapped)
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps


def test_an_unknown_variant_is_a_value_error_naming_the_known_ones():
    with pytest.raises(ValueError, match="nope.*known variants: empty-close, .*hooks-far"):
        hgb.PointEnv("nope")
    with pytest.raises(OSError, match="no-such-map.toml"):
        hgb.PointEnv("no-such-map.toml")


def test_the_same_seed_gives_the_same_episodes():
    a, b = hgb.PointEnv("hooks-far"), hgb.PointEnv("hooks-far")
    first = [a.reset(seed=5)[0]["desired_goal"]] + [a.reset()[0]["desired_goal"] for _ in range(3)]
    second = [b.reset(seed=5)[0]["desired_goal"]] + [b.reset()[0]["desired_goal"] for _ in range(3)]
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first[0], first[1])


def drive(env, obs, steps):
    """Steps straight toward the goal (each move clipped to the action bound)."""
    bound = env.action_space.high
    for _ in range(steps):
        move = np.clip(obs["desired_goal"] - obs["achieved_goal"], -bound, bound)
        obs, reward, terminated, truncated, info = env.step(move)
        if terminated or truncated:
            return obs, reward, terminated, truncated, info
    raise AssertionError("the episode did not end")


def test_reaching_the_goal_terminates_with_reward_zero_and_the_step_limit_truncates():
    env = hgb.PointEnv("empty-close", seed=0)
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = drive(env, obs, env.max_episode_steps)
    assert (reward, terminated, truncated, info["is_success"]) == (0.0, True, False, True)
    gap = np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"])
    assert gap <= env.success_radius

    # hooks-far's goal is behind two walls: walking straight at it never gets there
    env = hgb.PointEnv("hooks-far", seed=0)
    obs, _ = env.reset(seed=0)
    steps = 0
    while True:
        obs, reward, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert (steps, reward, terminated, truncated) == (env.max_episode_steps, -1.0, False, True)


def test_compute_reward_is_vectorised_and_agrees_with_step():
    env = hgb.PointEnv("oneline-mid", seed=3)
    achieved, desired, rewards = [], [], []
    for _ in range(5):
        obs, _ = env.reset()
        done = False
        while not done:
            obs, r, terminated, truncated, _ = env.step(env.action_space.sample())
            achieved.append(obs["achieved_goal"])
            desired.append(obs["desired_goal"])
            rewards.append(r)
            done = terminated or truncated
    achieved, desired = np.array(achieved), np.array(desired)
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, None), rewards)
    # HER relabels with achieved goals: each one reaches itself
    assert set(env.compute_reward(achieved, achieved, None)) == {0.0}
    # any leading shape, and one pair gives a float
    grid = env.compute_reward(achieved[:6].reshape(2, 3, 2), desired[:6].reshape(2, 3, 2), None)
    assert grid.shape == (2, 3)
    np.testing.assert_array_equal(grid.reshape(-1), rewards[:6])
    one = env.compute_reward(np.array([1.0, 1.0]), np.array([1.0, 1.0 + 0.9 * env.success_radius]), {})
    far = env.compute_reward(np.array([1.0, 1.0]), np.array([1.0, 1.0 + 1.1 * env.success_radius]), {})
    assert (one, far) == (0.0, -1.0)
    t = env.compute_terminated(achieved, desired, None)
    np.testing.assert_array_equal(t, np.array(rewards) == 0.0)
    with pytest.raises(ValueError, match="last axis must have 2 numbers"):
        env.compute_reward(np.zeros((4, 3)), np.zeros((4, 3)), None)
