"""An hgb PointMaze run to profile: HGB-DDPG, the critic's distance and HER, thresholds at 5
steps, seed 0, 60 episodes (bench-suite/reports/gym/profile.md runs it under perf)."""
import gymnasium, gymnasium_robotics, hgb
gymnasium.register_envs(gymnasium_robotics)
env = gymnasium.make("PointMaze_UMaze-v3", continuing_task=False)
run = hgb.train("hgb", env, out="runs/profile-pointmaze", seed=0, episodes=60, force=True,
    **{"distance.kind": "critic", "ddpg.her": {"strategy": "future", "k": 4},
       "sgm.tau": 5.0, "sgm.max_distance": 5.0, "planner.close_enough": 2.5})
print(run.summary)
