"""Benchmark (not a test): environment steps per second of omr's Gymnasium environments
beside Gymnasium's SyncVectorEnv of the same single environment and a MuJoCo environment
stepped the same way, and the scaling of omr.simulate_many over workers, in one run.

    pip install "./crates/omr-py[gym]" "gymnasium[mujoco]"
    python crates/omr-py/benchmarks/env_throughput.py [--seconds 2] [--rounds 3]

Rows (random actions drawn before timing, reset outside the timed loop, every variant
timed in turn, round by round, so all see the same load; the figure is the median over the
rounds of env steps per wall second, an env step being one control period of one env):

- `omr/Tracking-v0`, one env through `gymnasium.make` (wrappers included);
- the same under `gymnasium.vector.SyncVectorEnv` (`make_vec(..., vectorization_mode="sync")`)
  at N = 16 and 256;
- omr's vector env (`make_vec(..., vectorization_mode="vector_entry_point")`) at N = 1, 16
  and 256: the N plants stepped in one call in Rust, in parallel;
- `InvertedPendulum-v5` (MuJoCo), one env and SyncVectorEnv at N = 16;
- `omr.simulate_many` of 8 runs of paper-fig4 (`rbf`, 100 s each) with workers = 1 and 2
  (wall time, and the ratio).

The table it prints is what BENCHMARKS.md records, with the date and the load average.
"""

import argparse
import os
import platform
import statistics
import time

import gymnasium as gym
import numpy as np

import omr
import omr.envs  # noqa: F401  (registers omr/Tracking-v0)

SCENARIO = "paper-fig4"


def timed_steps(env, actions, seconds):
    """Env steps per wall second of `env.step` over `actions` (cycled) for about `seconds`."""
    n_env = getattr(env, "num_envs", 1)
    steps = 0
    i = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for _ in range(100):
            env.step(actions[i % len(actions)])
            i += 1
        steps += 100
        now = time.perf_counter()
        if now >= deadline:
            return steps * n_env / (now - start)


def single(make):
    env = make()
    env.reset(seed=0)
    env.action_space.seed(0)
    return env, [env.action_space.sample() for _ in range(1000)]


def vector(make, n):
    env = make(n)
    env.reset(seed=0)
    env.action_space.seed(0)
    return env, [env.action_space.sample() for _ in range(200)]


def variants(with_mujoco):
    v = {
        "omr/Tracking-v0, one env": lambda: single(lambda: gym.make("omr/Tracking-v0", scenario=SCENARIO)),
    }
    for n in (16, 256):
        v[f"omr/Tracking-v0, SyncVectorEnv N = {n}"] = (lambda n: lambda: vector(
            lambda k: gym.make_vec("omr/Tracking-v0", num_envs=k, vectorization_mode="sync", scenario=SCENARIO), n))(n)
    for n in (1, 16, 256):
        v[f"omr vector env N = {n}"] = (lambda n: lambda: vector(
            lambda k: gym.make_vec("omr/Tracking-v0", num_envs=k, vectorization_mode="vector_entry_point",
                                   scenario=SCENARIO), n))(n)
    if with_mujoco:
        v["InvertedPendulum-v5 (MuJoCo), one env"] = lambda: single(lambda: gym.make("InvertedPendulum-v5"))
        v["InvertedPendulum-v5, SyncVectorEnv N = 16"] = lambda: vector(
            lambda n: gym.make_vec("InvertedPendulum-v5", num_envs=n, vectorization_mode="sync"), 16
        )
    return v


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=2.0, help="timed seconds per variant per round")
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    try:
        import mujoco  # noqa: F401
        with_mujoco = True
    except ImportError:
        with_mujoco = False
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; load {os.getloadavg()}")
    built = {name: make() for name, make in variants(with_mujoco).items()}
    rates = {name: [] for name in built}
    for _ in range(args.rounds):
        for name, (env, acts) in built.items():
            rates[name].append(timed_steps(env, acts, args.seconds))
    # simulate_many: 8 runs of 100 s, one worker against two, interleaved.
    jobs = [(SCENARIO, "rbf", seed) for seed in range(1, 9)]
    walls = {1: [], 2: []}
    for _ in range(args.rounds):
        for w in (1, 2):
            t0 = time.perf_counter()
            omr.simulate_many(jobs, workers=w)
            walls[w].append(time.perf_counter() - t0)
    print(f"load after {os.getloadavg()}")
    print()
    print("| variant | env steps / s, median (rounds) |")
    print("|---|---|")
    for name, r in rates.items():
        print(f"| {name} | {statistics.median(r):,.0f} ({', '.join(f'{x:,.0f}' for x in r)}) |")
    sync = statistics.median(rates["omr/Tracking-v0, SyncVectorEnv N = 256"])
    vec = statistics.median(rates["omr vector env N = 256"])
    print()
    print(f"vector env N = 256 over SyncVectorEnv N = 256 of the single env: {vec / sync:.1f}x")
    if with_mujoco:
        mj = statistics.median(rates["InvertedPendulum-v5 (MuJoCo), one env"])
        mjv = statistics.median(rates["InvertedPendulum-v5, SyncVectorEnv N = 16"])
        print(f"vector env N = 256 over MuJoCo one env: {vec / mj:.1f}x; over MuJoCo SyncVectorEnv N = 16: {vec / mjv:.1f}x")
    w1, w2 = statistics.median(walls[1]), statistics.median(walls[2])
    print(f"simulate_many, 8 x 100 s of {SCENARIO}: workers = 1 {w1:.2f} s, workers = 2 {w2:.2f} s, {w1 / w2:.2f}x")


if __name__ == "__main__":
    main()
