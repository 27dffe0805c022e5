"""Benchmark: steps per second of the pointing environment, single and batched, and a profile.

Every figure is printed with its ratio to a baseline measured in the same run: gymnasium's
``Pendulum-v1`` (unwrapped), a one-joint environment in plain NumPy. Goals (issue 5): at least
20,000 steps/s for one environment and 100,000 steps/s batched, reward and fatigue included.

Each measurement is the best of three repeats (the machine is shared); actions are drawn
uniformly from the action space beforehand (a thrashing arm that often meets its joint stops,
the costlier case) or are all zero (the arm hangs). Run with ``python benchmarks/bench_env.py``.
"""

from __future__ import annotations

import cProfile
import os
import pstats
import sys
import time
from collections import defaultdict

import gymnasium as gym
import numpy as np
import pinocchio as pin

import rl
from rl import _kernels as K
from rl.env import check_action
from threecc import kernels as threecc_kernels

REPEATS = 3
SINGLE_STEPS = 4000
BATCH_STEPS = 300
GOAL_SINGLE = 20_000
GOAL_BATCH = 100_000


def best_rate(run, steps_per_call: int, calls: int) -> float:
    """Steps per second: the best of `REPEATS` timings of `calls` calls of `run`."""
    best = np.inf
    for _ in range(REPEATS):
        start = time.perf_counter()
        for k in range(calls):
            run(k)
        best = min(best, time.perf_counter() - start)
    return steps_per_call * calls / best


def single_rate(env, actions) -> float:
    env.reset(seed=0)
    for k in range(200):  # compile and warm up
        env.step(actions[k % len(actions)])

    def run(k):
        _, _, terminated, truncated, _ = env.step(actions[k])
        if terminated or truncated:
            env.reset()

    return best_rate(run, 1, len(actions))


def batch_rate(n: int, kind: str, **kwargs) -> float:
    envs = rl.PointingVectorEnv(n, **kwargs)
    envs.reset(seed=0)
    rng = np.random.default_rng(1)
    if kind == "random":
        actions = rng.uniform(-1.0, 1.0, (BATCH_STEPS, n, 4))
    else:
        actions = np.zeros((BATCH_STEPS, n, 4))
    for k in range(20):
        envs.step(actions[k])
    return best_rate(lambda k: envs.step(actions[k]), n, BATCH_STEPS)


def baseline_rate() -> float:
    env = gym.make("Pendulum-v1").unwrapped
    actions = np.random.default_rng(0).uniform(-2.0, 2.0, (SINGLE_STEPS, 1)).astype(np.float32)
    return single_rate(env, actions)


def line(label: str, rate: float, baseline: float, goal: float | None = None) -> None:
    extra = "" if goal is None else f"   goal {goal:,.0f}: {'met' if rate >= goal else 'NOT met'}"
    print(f"  {label:44s} {rate:10,.0f} steps/s  {rate / baseline:5.2f}x baseline{extra}")


def _kernels_call(core, action2d):
    """The rl stages of one step other than the physics, as PointingCore.step calls them."""
    core.control(action2d)
    K.split_load(core.torque, core.controller, core.load)
    core.score()
    core.advance_clock()


def component_times(n: int, substeps: int) -> dict[str, float]:
    """Microseconds per step (of all `n` environments) of each part, each timed alone.

    n = 1 times `PointingEnv.step`, larger n `PointingVectorEnv.step`, under random actions.
    The arm physics replays the arm states, torques and fatigue loads that a run of those
    steps met, in order (so each call starts where the last ended, as in the environment);
    the state copies of the replay are timed alone and taken off.
    """
    if n == 1:
        env = rl.PointingEnv(substeps=substeps)
    else:  # no truncation (and so no resets) within the timings
        env = rl.PointingVectorEnv(n, substeps=substeps, max_episode_steps=10**9)
    env.reset(seed=0)
    core = env._core
    rng = np.random.default_rng(2)
    shape = (4,) if n == 1 else (n, 4)
    calls = max(20000 // n, 300)
    actions = rng.uniform(-1.0, 1.0, (calls, *shape))
    for k in range(50):
        env.step(actions[k])
    MA, MF, MR = core._fatigue
    record = []
    for k in range(calls):
        env.step(actions[k])
        arrays = (core.q, core.v, core.tau, core.load, MA, MF, MR)
        record.append(tuple(x.copy() for x in arrays))
    # Inputs of step k + 1: the state after step k, the torques and loads of step k + 1.
    inputs = [
        (q, v, record[k + 1][2], record[k + 1][3], ma, mf, mr)
        for k, (q, v, _, _, ma, mf, mr) in enumerate(record[:-1])
    ]
    action2d = np.asarray(actions[0], dtype=float).reshape(n, 4)

    def per_call(f) -> float:
        for k in range(5):
            f(k)
        best = np.inf
        for _ in range(REPEATS):
            start = time.perf_counter()
            for k in range(len(inputs)):
                f(k)
            best = min(best, time.perf_counter() - start)
        return best / len(inputs) * 1e6

    def copy_arm_state(k):
        q, v, tau = inputs[k][:3]
        core.q[:] = q
        core.v[:] = v
        core.tau[:] = tau

    def physics(k):
        copy_arm_state(k)
        core._batch.advance(
            core.q, core.v, core.tau, core.h, core.substeps, core.torque, core.segments
        )

    def copy_fatigue_state(k):
        load, ma, mf, mr = inputs[k][3:]
        core.load[:] = load
        MA[:], MF[:], MR[:] = ma, mf, mr

    def fatigue(k):
        copy_fatigue_state(k)
        threecc_kernels.step_many(
            MA, MF, MR, core._load_flat, core._fatigue_dt, *core._fatigue_constants, MA, MF, MR
        )

    def pinocchio_physics(k):
        # The same physics through arm.Arm, arm by arm (the environment before ArmBatch).
        q, v, tau = inputs[k][:3]
        for i, arm in enumerate(core.arms):
            qi, vi, ti = q[i], v[i], tau[i]
            for _ in range(substeps):
                qi, vi = arm.step(qi, vi, ti, core.h)
            a = pin.aba(arm.model, arm.data, qi, vi, ti)
            arm.shoulder_torque(qi, vi, a)
            arm.observe(qi, vi, core.segments[i])

    info = (lambda k: core.info(0)) if n == 1 else (lambda k: env._step_info())
    parts = {
        f"arm physics (ArmBatch.advance: {substeps} sub-steps, torque, observation)": physics,
        "threecc kernel (six 3CC-r models per arm)": fatigue,
        "rl kernels (action, load, reward, task, obs)": lambda k: _kernels_call(core, action2d),
        "info": info,
        "action check": lambda k: check_action(actions[k], shape),
    }
    clock = core.task.copy()
    times = {name: per_call(f) for name, f in parts.items()}
    core.task[:] = clock  # the kernels' calls moved the task clock on
    physics_name, fatigue_name = list(parts)[:2]
    times[physics_name] -= per_call(copy_arm_state)
    times[fatigue_name] -= per_call(copy_fatigue_state)
    total = per_call(lambda k: env.step(actions[k]))
    times["Python glue (the rest)"] = total - sum(times.values())
    times["total step"] = total
    times["for comparison: the arm physics through arm.Arm"] = per_call(pinocchio_physics)
    return times


def profile_single(substeps: int, steps: int = 20000) -> None:
    env = rl.PointingEnv(substeps=substeps)
    env.reset(seed=0)
    actions = np.random.default_rng(3).uniform(-1.0, 1.0, (steps, 4))
    for k in range(100):
        env.step(actions[k])
    profiler = cProfile.Profile()
    profiler.enable()
    for k in range(steps):
        env.step(actions[k])
    profiler.disable()
    stats = pstats.Stats(profiler)
    by_package = defaultdict(float)
    for (filename, _, _), (_, _, tottime, _, _) in stats.stats.items():
        name = filename.replace(os.sep, "/")
        for package in ("/rl/", "/arm/", "/threecc/", "numpy", "gymnasium"):
            if package in name:
                by_package[package.strip("/")] += tottime
                break
        else:
            by_package["builtins and C extensions (pinocchio, numba)"] += tottime
    total = sum(by_package.values())
    print(f"  cProfile, {steps} single steps, random actions (own time by package):")
    for package, seconds in sorted(by_package.items(), key=lambda kv: -kv[1]):
        print(f"    {package:48s} {100 * seconds / total:5.1f} %")
    print("  top functions by own time:")
    stats.sort_stats("tottime")
    width = 0
    rows = []
    for func in stats.fcn_list[:10]:
        _, ncalls, tottime, _, _ = stats.stats[func]
        filename, lineno, name = func
        label = f"{os.path.basename(filename)}:{lineno}({name})"
        width = max(width, len(label))
        rows.append((label, tottime, ncalls))
    for label, tottime, ncalls in rows:
        per_step = 1e6 * tottime / steps
        print(f"    {label:{width}s} {per_step:6.2f} µs/step  ({ncalls / steps:.0f} calls)")


def main() -> int:
    print(f"bench_env: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    baseline = baseline_rate()
    print(f"  baseline: Pendulum-v1 (unwrapped) {baseline:,.0f} steps/s")
    rng = np.random.default_rng(0)
    random_actions = rng.uniform(-1.0, 1.0, (SINGLE_STEPS, 4))
    zero_actions = np.zeros((SINGLE_STEPS, 4))
    substeps = rl.PointingEnv()._core.substeps

    print(f"single environment (dt 0.05 s, {substeps} sub-steps, 3CC-r effort):")
    line(
        "PointingEnv, random actions",
        single_rate(rl.PointingEnv(), random_actions),
        baseline,
        GOAL_SINGLE,
    )
    line(
        "PointingEnv, zero action",
        single_rate(rl.PointingEnv(), zero_actions),
        baseline,
        GOAL_SINGLE,
    )
    line(
        "PointingEnv, instantaneous effort, random",
        single_rate(rl.PointingEnv(effort="instantaneous"), random_actions),
        baseline,
        GOAL_SINGLE,
    )
    line(
        "gym.make (TimeLimit, order and env checkers)",
        single_rate(gym.make("rl/MidAirPointing-v0"), random_actions),
        baseline,
    )
    for n in (1, 2, 8):
        line(
            f"PointingEnv, {n} sub-steps, random actions",
            single_rate(rl.PointingEnv(substeps=n), random_actions),
            baseline,
        )

    print("batched (PointingVectorEnv, steps/s counts every environment):")
    for n in (16, 64):
        for kind in ("random", "zero"):
            line(f"N = {n}, {kind} actions", batch_rate(n, kind), baseline, GOAL_BATCH)
    line("N = 64, 1 sub-step, random actions", batch_rate(64, "random", substeps=1), baseline)

    for n in (1, 64):
        label = "one environment" if n == 1 else f"{n} environments"
        print(f"where the time goes ({label}, µs per step, each part timed alone):")
        parts = component_times(n, substeps)
        total = parts["total step"]
        for name, us in parts.items():
            print(f"  {name:68s} {us:8.2f} µs  {100 * us / total:5.1f} %")
    profile_single(substeps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
