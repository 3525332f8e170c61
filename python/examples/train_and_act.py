"""Train PEARL on Office from Python, load the learned policy and run it in the Gymnasium
environment.

    python python/examples/train_and_act.py [OUT_DIR]

One trial of the reference preset (5 000 episodes, a few seconds); the run directory is the
same as `pearl train --domain office --trials 1 --out OUT_DIR` writes.
"""

import sys

import gymnasium as gym

import pearl_rs

out = sys.argv[1] if len(sys.argv) > 1 else "runs/python-office"
result = pearl_rs.train(domain="office", trials=1, out=out, threads=1, no_plot=True)
print("final greedy success per trial:", result.final_success)
print("greedy success at each evaluation:", result.eval_success[0])

policy = pearl_rs.Policy.load(f"{out}/trial_0/policy.bin")
env = gym.make("pearl_rs/Office-v0")
obs, _ = env.reset(seed=1)
for t in range(env.unwrapped.spec.max_episode_steps or 400):
    label, params = policy.act(obs)
    action = [b.low.copy() for b in env.action_space.spaces[1:]]
    action[label] = params
    obs, reward, terminated, truncated, info = env.step((label, *action))
    if terminated or truncated:
        break
print(f"episode ended after {t + 1} steps, success = {info['success']}")
