"""
The mid-air pointing environment
================================

:class:`rl.PointingEnv` is the simulated user study of the thesis (Cheema et al., CHI 2020):
an arm of four joints (three shoulder rotations, elbow flexion) driven by joint torques,
seven ISO 9241-9 targets of 10 cm on a circle of 30 cm in front of the right shoulder,
highlighted in the reciprocal order (0, 4, 1, 5, 2, 6, 3) and switching every 1.3 s, and rests
without a target in between. Six 3CC-r models follow the shoulder's load, split per world axis
into a positive and a negative direction; the reward trades pointing,
``exp(-d² / 0.15²)`` or 1 on a hit, against effort.

No learned policy here (that is :class:`rl.PPO`'s job): a hand-made operational-space PD
controller, written from Pinocchio in a few lines, runs the thesis's evaluation protocol G1
(switch time 1.3 s, four 60 s pointing periods, rests of 20, 5, 15 and 10 s), to show what
the environment reports. It pulls the fingertip towards the target with a virtual spring and
damper on top of gravity compensation, and lets go during the rests.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

import arm
import rl

env = rl.PointingEnv(render_mode="rgb_array", random_initial_fatigue=False)
options = {
    "zone": rl.Zone(height=0.0, distance=0.45),  # shoulder height, arm half bent
    "schedule": rl.Schedule.protocol("G1"),
    "anthropometry": arm.Anthropometry.thesis("male"),
}
obs, info = env.reset(seed=0, options=options)
model = env.arm.model
data = model.createData()
tip = model.getFrameId("fingertip")


def controller(obs, q, v, kp=60.0, kd=8.0, kv=1.0):
    """Fingertip force kp·e - kd·ẋ through the Jacobian, gravity compensated, in MVTs."""
    if obs[25]:  # resting: no target, let the arm hang
        return np.zeros(4)
    gravity = pin.rnea(model, data, q, np.zeros(4), np.zeros(4))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jacobian = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
    force = kp * obs[21:24] - kd * (jacobian @ v)
    return np.clip((gravity + jacobian.T @ force - kv * v) / env.arm.mvt, -1.0, 1.0)


# %%
# Run the protocol, 290 s or 5800 control steps of 0.05 s; the episode is truncated at the
# schedule's end. Every step's ``info`` carries the distance, the hit flag, the reward terms,
# the shoulder torque, its target load and the six 3CC-r states.

frames, frame_steps = [], (6, 24, 31, 1250)
log = {key: [] for key in ("time", "distance", "hit", "reward", "load", "MF")}
truncated = False
while not truncated:
    obs, reward, terminated, truncated, info = env.step(controller(obs, info["q"], info["v"]))
    log["time"].append(info["time"])
    log["distance"].append(info["distance"])
    log["hit"].append(info["hit"])
    log["reward"].append(reward)
    log["load"].append(info["target_load"])
    log["MF"].append(info["fatigue"].MF)
    if len(log["time"]) in frame_steps:
        frames.append(env.render())
log = {key: np.array(value) for key, value in log.items()}
rest = np.isnan(log["distance"])
bounds = np.cumsum([0.0, *rl.Schedule.protocol("G1").periods])
for p in range(4):
    during = (log["time"] > bounds[2 * p]) & (log["time"] <= bounds[2 * p + 1])
    print(f"pointing period {p + 1}: fingertip on the target {log['hit'][during].mean():.0%}")

# %%
# What :meth:`~rl.PointingEnv.render` draws: the arm (blue) with a sketch of the body, the
# seven targets, and the current one (red, green on a hit). The title gives the time and the
# most fatigued of the six 3CC-r models. The last frame is from the first rest.

fig, axes = plt.subplots(2, 2, figsize=(9, 9))
for ax, frame in zip(axes.flat, frames, strict=True):
    ax.imshow(frame[4:470, 10:470])  # the frame's title included
    ax.set_axis_off()
fig.tight_layout()

# %%
# The first 15 s: each switch (every 1.3 s) sends the fingertip across the circle, the
# controller gets there in a few tenths of a second and holds the target (a hit gives
# ρ_P = 1, so ρ = 1 + 10⁻⁴ ρ_F).

first = log["time"] <= 15.0
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
ax1.plot(log["time"][first], log["distance"][first], color="tab:blue")
ax1.axhline(0.05, color="tab:green", ls="--", lw=1, label="target radius")
ax1.set_ylabel("distance to target (m)")
ax1.legend(loc="upper right")
ax2.plot(log["time"][first], log["reward"][first], color="tab:red")
ax2.set_ylabel("reward ρ")
ax2.set_xlabel("time (s)")
fig.tight_layout()

# %%
# Over the protocol: the shoulder load of each direction (2 s averages) and the fatigued
# compartment M_F of its 3CC-r model. Fatigue builds while pointing and recovers in the
# rests (shaded), faster than it built (the thesis's r = 7.5 boosts recovery). After the long
# first rest the arm hangs straight, a singular pose for this simple controller, which then
# takes a while to find its way back to the targets.

names = ["+x", "-x", "+y", "-y", "+z", "-z"]
window = round(2.0 / env.dt)
t = log["time"]
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
for ax in (ax1, ax2):
    ax.fill_between(t, 0, 1, where=rest, color="0.9", transform=ax.get_xaxis_transform())
for m in range(6):
    smooth = np.convolve(log["load"][:, m], np.ones(window) / window, mode="same")
    ax1.plot(t, smooth, lw=1, label=f"TL {names[m]}")
    ax2.plot(t, log["MF"][:, m], lw=1.5)
ax1.set_ylabel("target load (%MVC)")
ax1.legend(ncol=6, fontsize=7, loc="upper right")
ax2.set_ylabel("M_F (%MVC)")
ax2.set_xlabel("time (s)")
fig.tight_layout()

# %%
# :func:`rl.record_episode` writes an episode to an animated GIF (or an MP4 where ffmpeg is
# installed), atomically; here 20 steps of the arm relaxing under the zero action.

with tempfile.TemporaryDirectory() as folder:
    path = rl.record_episode(env, Path(folder) / "relax.gif", seed=1, max_steps=20)
    print(f"{path.name}: {path.stat().st_size / 1024:.0f} KiB, 21 frames")
env.close()
plt.show()
