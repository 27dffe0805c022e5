"""
Does the agent rest like a person? Naturalness on the protocol
===============================================================

The thesis measures how natural a pointing agent moves with
:math:`\\eta = 4 - (d_E + \\varphi_E + \\varphi_A + v_A)`: while pointing, the elbow should not
stick out to the side (:math:`d_E`); while resting, the upper arm should hang down
(:math:`\\varphi_A`), the elbow be straight (:math:`\\varphi_E`) and the hand still
(:math:`v_A`) (:mod:`validation.metrics`). This example runs the shipped agent through the
protocol and shows the two angles behind :math:`\\varphi_E` and :math:`\\varphi_A` over time,
beside the same agent forced to relax completely during the rests (no torque at all).
"""

import matplotlib.pyplot as plt
import numpy as np

from rl import load_policy
from validation.evaluate import evaluation_subjects, policy_env_kwargs
from validation.metrics import naturalness_terms, summarize
from validation.protocol import SHIPPED_POLICY, run_protocol

policy = load_policy(SHIPPED_POLICY)
env_kwargs = policy_env_kwargs(SHIPPED_POLICY)
subjects = evaluation_subjects()["shoulder-bent"][:2]


def relaxed_at_rest(obs):
    """The shipped policy, but no torque while resting (observation 25 is the rest flag)."""
    action = np.array(policy(obs), copy=True)
    action[obs[:, 25] > 0.5] = 0.0
    return action


runs = {
    "shipped policy": run_protocol(
        policy, subjects, "shoulder-bent", "G1", env_kwargs=env_kwargs, progress=False
    ),
    "no torque while resting": run_protocol(
        relaxed_at_rest, subjects, "shoulder-bent", "G1", env_kwargs=env_kwargs, progress=False
    ),
}


def angles(record):
    """Elbow flexion and the upper arm's angle from straight down, degrees."""
    upper = record.elbow
    forearm = record.wrist - record.elbow

    def between(u, v):
        return np.degrees(
            np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.einsum("ij,ij->i", u, v))
        )

    return between(upper, forearm), between(upper, np.broadcast_to([0.0, 0.0, -1.0], upper.shape))


# %%
# One subject, the first two minutes; the grey band is the first rest. While resting, the
# shipped agent holds its elbow against the stop at 150° of flexion and the upper arm 40° from
# straight down, the hand near the shoulder and ready for the next target. Relaxed, the arm
# falls straight and swings (the arm's passive damping is light); when the targets return, this
# subject's agent flails and ends with the arm pinned against its stops, 120° from down: the
# policy never learned to start pointing from a swinging arm.

fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, layout="constrained")
# The relaxed agent is drawn first: until the first rest the two are the same agent, and the
# shipped policy's line then lies on top of it.
for (label, result), color in reversed(
    list(zip(runs.items(), ("tab:blue", "tab:orange"), strict=True))
):
    run = result[0]
    flexion, arm_angle = angles(run.record)
    keep = run.time <= 120.0
    axes[0].plot(run.time[keep], flexion[keep], color=color, lw=1, label=label)
    axes[1].plot(run.time[keep], arm_angle[keep], color=color, lw=1, label=label)
resting = runs["shipped policy"][0].record.resting
time = runs["shipped policy"][0].time
for ax in axes:
    ax.fill_between(
        time[time <= 120.0],
        0,
        1,
        where=resting[time <= 120.0],
        color="0.85",
        transform=ax.get_xaxis_transform(),
        label="rest",
    )
    ax.grid(alpha=0.3)
axes[0].set(ylabel="elbow flexion (°)", ylim=(-5, 185))
axes[1].set(ylabel="upper arm from down (°)", xlabel="time (s)", ylim=(-5, 185))
fig.legend(*axes[0].get_legend_handles_labels(), loc="outside upper center", ncols=3)
plt.show()

# %%
# The four terms for these two subjects (means over the steps each concerns), and η. Relaxing
# at rest trades φ_E and φ_A for v_A; on the full evaluation (20 subjects) it raises η from
# 2.89 to 3.21 and lowers the hit rate from 0.99 to 0.84, because every pointing period then
# starts from the hanging arm. The documentation's page on the pointing agent says why the
# thesis's reward does not ask for a natural rest.

for label, result in runs.items():
    summary = summarize([r.record for r in result])
    terms = [naturalness_terms(r.record) for r in result]
    shown = ", ".join(f"{k} {np.median([t[k] for t in terms]):.2f}" for k in terms[0])
    print(f"{label:>24}: {shown}; eta {summary.naturalness:.2f}, hit rate {summary.hit_rate:.2f}")
