"""Steps per second of pearl's environments from Python, beside the reference Python
environments where they are given.

    python python/bench/steps_per_second.py [--steps N] [--repeats R]
        [--reference-pearl DIR] [--gym-goal DIR]

For each pearl_rs environment: random in-bounds actions (drawn before the clock starts) are
stepped through (a) ``gym.make(id)`` (Gymnasium's wrappers included), (b) the unwrapped
environment, (c) the native ``CoreEnv.step`` alone; an episode end resets (seeded once
before the clock starts, then continuing the stream, as a training loop does). The median of R
runs of N steps is printed.

``--reference-pearl DIR``: a checkout of the reference PEARL code (its ``environments/``
package; Office, Pinball, Transport ("logistics") are pure Python), stepped the same way with
the settings of its YAML files. ``--gym-goal DIR``: a checkout of gym-goal (needs the old
``gym`` package and pygame), its ``GoalEnv`` stepped with the same kind of actions. Neither is
part of this repository; the script imports them from the paths given.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np


def measure(step, reset, actions, steps):
    reset()
    n = len(actions)
    t0 = time.perf_counter()
    for i in range(steps):
        if step(actions[i % n]):
            reset()
    return steps / (time.perf_counter() - t0)


def median_rate(fn, repeats):
    return statistics.median(fn() for _ in range(repeats))


def pearl_rates(steps, repeats):
    import gymnasium as gym

    import pearl_rs

    out = []
    for env_id in sorted(pearl_rs.ENV_IDS):
        env = gym.make(env_id)
        rng = np.random.default_rng(0)
        acts = []
        for _ in range(4096):
            k = int(rng.integers(env.action_space.spaces[0].n))
            tup = [b.low.copy() for b in env.action_space.spaces[1:]]
            b = env.action_space.spaces[1 + k]
            tup[k] = rng.uniform(b.low, b.high)
            acts.append((k, *tup))
        # Seeded once, as a training loop does; later resets continue the stream.
        env.reset(seed=0)

        def wrapped():
            def step(a):
                _, _, term, trunc, _ = env.step(a)
                return term or trunc

            return measure(step, env.reset, acts, steps)

        raw = env.unwrapped

        def unwrapped():
            def step(a):
                _, _, term, trunc, _ = raw.step(a)
                return term or trunc

            return measure(step, raw.reset, acts, steps)

        core = raw._core
        flat = [(a[0], *a[1 + a[0]].tolist()) for a in acts]

        def native():
            def step(a):
                r = core.step(*a)
                return r[2] or r[3]

            core.seed(1)
            return measure(step, core.reset, flat, steps)

        out.append((env_id, median_rate(wrapped, repeats), median_rate(unwrapped, repeats),
                    median_rate(native, repeats)))
    return out


def reference_pearl_rates(root, steps, repeats):
    """The reference code's own environments, built as its main.py builds them with the
    settings of its YAML files (yamls/<domain>_flexible_0.yaml)."""
    sys.path.insert(0, root)
    cwd = os.getcwd()
    os.chdir(root)  # the reference reads its maps relative to the working directory
    try:
        from environments.envs.logistics_param_actions import MulticityParamActionsEnv
        from environments.envs.office_param_actions import OfficeParamActionsEnv
        from environments.envs.pinball_param_actions import PinballEnv

        office = OfficeParamActionsEnv(map_name="office.cfg")
        office.initialize_problem(start_pos=(0.05, 0.05), coffee_pos=(0.1, 0.8), mail_pos=(0.54, 0.55),
                                  target_pos=(0.95, 0.95), step_max=400)
        pinball = PinballEnv(map_name="pinball_simple.cfg")
        pinball.initialize_problem(step_max=600)
        transport = MulticityParamActionsEnv()
        transport.initialize_problem(
            start_pos=(0.2, 0.7), agent_city=0, package_pos=(0.2, 0.7), package_city=1,
            target_pos=(0.2, 0.7), target_city=2,
            airport_city1=[(0.35, 0.7), (0.9, 0.35), (0.9, 0.7)],
            airport_city2=[(0.2, 0.25), (0.5, 0.7), (0.7, 0.25)],
            airport_city3=[(0.4, 0.7), (0.7, 0.35), (0.75, 0.7)], step_max=400)
        out = []
        for name, env in (("Office", office), ("Pinball", pinball), ("Transport (logistics)", transport)):
            env.seed(0)
            ranges = env.get_action_param_ranges()
            integer = getattr(env, "is_int_discrete_action_params", {})
            rng = np.random.default_rng(0)
            acts = []
            for _ in range(4096):
                k = int(rng.integers(env.action_size))
                lo, hi = ranges[k][0]
                p = float(rng.integers(lo, hi)) if integer.get(k) and hi > lo else float(rng.uniform(lo, hi))
                acts.append((k, [p]))  # integer parameters: the reference draws below hi

            def step(a, env=env):
                r = env.step(a)
                return bool(r[2]) or (len(r) > 4 and bool(r[3]))

            out.append((f"reference PEARL {name}",
                        median_rate(lambda env=env, step=step, acts=acts: measure(step, env.reset, acts, steps), repeats)))
        return out
    finally:
        os.chdir(cwd)


def gym_goal_rates(root, steps, repeats):
    sys.path.insert(0, root)
    from gym_goal.envs.goal_env import GoalEnv

    env = GoalEnv()
    # gym 0.10's seeding gave a RandomState, which gym-goal calls (random_sample); newer gym
    # gives a Generator.
    env.np_random = np.random.RandomState(0)
    rng = np.random.default_rng(0)
    acts = []
    for _ in range(4096):
        k = int(rng.integers(3))
        params = [rng.uniform(b.low, b.high).astype(np.float32) for b in env.action_space.spaces[1].spaces]
        acts.append((k, params))

    def step(a):
        return bool(env.step(a)[2])

    return [("gym-goal Goal-v0 (upstream Python)", median_rate(lambda: measure(step, env.reset, acts, steps), repeats))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--reference-pearl", metavar="DIR")
    ap.add_argument("--gym-goal", metavar="DIR")
    ap.add_argument("--reference-steps", type=int, default=5_000,
                    help="steps per run of the (slow) reference environments")
    ap.add_argument("--skip-pearl", action="store_true", help="measure only the reference environments")
    args = ap.parse_args()
    if not args.skip_pearl:
        print(f"pearl_rs, median of {args.repeats} runs of {args.steps} steps (steps/s)")
        print(f"{'environment':<24} {'gym.make':>12} {'unwrapped':>12} {'CoreEnv.step':>14}")
        for env_id, w, u, n in pearl_rates(args.steps, args.repeats):
            print(f"{env_id:<24} {w:>12,.0f} {u:>12,.0f} {n:>14,.0f}")
    refs = []
    if args.reference_pearl:
        refs += reference_pearl_rates(args.reference_pearl, args.reference_steps, args.repeats)
    if args.gym_goal:
        refs += gym_goal_rates(args.gym_goal, args.reference_steps, args.repeats)
    if refs:
        print(f"reference environments, median of {args.repeats} runs of {args.reference_steps} steps (steps/s)")
        for name, r in refs:
            print(f"{name:<40} {r:>12,.0f}")


if __name__ == "__main__":
    main()
