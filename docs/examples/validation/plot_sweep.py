"""
The naturalness-accuracy sweep (Fig. 5.3)
=========================================

The reward of the pointing agent trades accuracy against effort through the fatigue
tolerance :math:`\\tau_F` of :math:`\\rho_F = \\exp(-E^2/\\tau_F^2)`: a small
:math:`\\tau_F` punishes every bit of effort, a large one lets the agent hold its arm up
however it likes. The thesis retrains an agent for each :math:`\\tau_F` from 0 to 0.5 in
steps of 0.02, for both effort models (3CC-r fatigue and instantaneous torque), and plots
each agent's median distance to the target and median time to reach it against its
naturalness :math:`\\eta` (Fig. 5.3).

:func:`validation.sweep.run_sweep` does this on
`Ray Tune <https://docs.ray.io/en/latest/tune/>`_, one trial per point (``python -m validation
sweep`` on the command line; ``--address`` sends the points to a cluster). Tune retries a point
that fails once, then it is reported; a sweep stopped or killed midway is continued by the same
command, which restores Tune's experiment: the finished points are not run again, the others
start again (a training from its checkpoint). Each finished point's record is kept under
``out/points/``.

Here first a sweep in miniature, run in this process (``backend="local"``) with a training
budget of two PPO updates, to show the mechanics; then the figure of a real, reduced sweep of
the human-like user on this project's 2-core machine, shipped with the documentation.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from rl import PPOSettings
from validation.sweep import SweepConfig, plot_sweep, read_sweep_csv, run_sweep

# %%
# A sweep in miniature
# --------------------
# Two values of :math:`\tau_F` with the 3CC-r effort model; a coarse 0.5 s control period
# and one agent per zone keep each point to a few seconds. These agents have barely started
# to learn, so their numbers say nothing about the trade-off: they show what a sweep writes.

tiny = PPOSettings(
    env_kwargs={"dt": 0.5},
    num_envs=2,
    num_steps=32,
    minibatch_size=32,
    total_steps=128,
    update_epochs=1,
)
config = SweepConfig(tiny, per_zone=1)
out = Path(tempfile.mkdtemp()) / "sweep"
result = run_sweep([0.1, 0.3], ["3cc-r"], out=out, config=config, backend="local", progress=False)
for path in sorted(out.rglob("*")):
    if path.is_file():
        print(path.relative_to(out))

# %%
# ``sweep.csv`` has one row per point: the thesis's measures over the 4 agents (medians over
# agents, the hit rate pooled), the training and evaluation times, and whether the point is on
# its effort model's Pareto front.

for row in result.rows:
    print(
        f"{row['effort']:>8} tau_F={row['tau_f']:.2f}: eta={row['naturalness']:.3f}, "
        f"distance={row['distance']:.3f} m, time={row['time_to_reach']:.2f} s, "
        f"front={row['pareto_distance']}"
    )

# %%
# Running the same sweep again trains nothing: both points are found finished (the same
# happens after a crash or Ctrl-C, for the points saved before it).

again = run_sweep([0.1, 0.3], ["3cc-r"], out=out, config=config, backend="local", progress=False)
print("trained:", [str(p) for p in again.trained], "skipped:", [str(p) for p in again.skipped])

# %%
# The real sweep
# --------------
# The shipped sweep (``docs/_static/sweep/sweep.csv``) trained the human-like user (the
# environment's default) at four values of :math:`\tau_F` for each effort model, with the
# default PPO settings (1e7 steps) and the target sizes of the shipped agent's training, and
# evaluated every point on the thesis's 20 agents; its CSV records how long each training took.
# On the left the median distance, on the right the median time to reach, both against
# :math:`\eta` (v_A over the largest resting speed among all the sweep's agents, as the thesis
# normalises it); filled markers are each effort model's Pareto front: no other point of that
# model is at least as natural and at least as accurate.

here = Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()
shipped = here.parents[1] / "_static" / "sweep" / "sweep.csv"
rows = read_sweep_csv(shipped)
fig = plot_sweep(rows, title=f"{rows[0]['total_steps']:,} training steps per point, seed 0")
hours = sum(r["train_s"] for r in rows) / 3600
print(f"{len(rows)} points, {hours:.1f} h of training in all, v_max {rows[0]['v_max']:.3f} m/s")
plt.show()

# %%
# What it shows. Every agent points, the 3CC-r agents a little more accurately: hit rates of
# 0.90 to 0.93 against 0.85 to 0.92 for instantaneous effort, at median distances of 67 to
# 77 mm. Naturalness hardly depends on :math:`\tau_F` or the effort model (η 2.7 to 3.2): the
# human-like user's arm hangs at rest whatever the fatigue term, because its control cost asks
# for it. Each point is one training seed; the page on the pointing agent compares four seeds of
# each model (:doc:`/pointing_agent`). The thesis's user's sweep (six values, 6e6 steps) is
# kept beside it as ``sweep-thesis.csv``.

import numpy as np

for effort in ("3cc-r", "instantaneous"):
    mine = [r for r in rows if r["effort"] == effort]
    eta = [r["naturalness"] for r in mine]
    hits = [r["hit_rate"] for r in mine]
    print(
        f"{effort:>13}: eta median {np.median(eta):.2f} (from {min(eta):.2f} to {max(eta):.2f}), "
        f"hit rate {min(hits):.2f} to {max(hits):.2f}"
    )
