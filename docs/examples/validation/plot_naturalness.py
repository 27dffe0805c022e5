"""
Does the agent rest like a person? Naturalness on the protocol
===============================================================

The thesis measures how natural a pointing agent moves with
:math:`\\eta = 4 - (d_E + \\varphi_E + \\varphi_A + v_A)`: while pointing, the elbow should not
stick out of the plane through shoulder, fingertip and gravity (:math:`d_E`); while resting, the
arm should hang down (:math:`\\varphi_A`), the elbow be straight (:math:`\\varphi_E`) and the
arm still (:math:`v_A`) (:mod:`validation.metrics`, the thesis's eqs. 5.2-5.6). This example
runs the two shipped agents through the protocol with the same subjects: the thesis's
(``model="thesis"``) and the human-like one (the environment's default), and shows the two
angles behind :math:`\\varphi_E` and :math:`\\varphi_A` over time.
"""

import matplotlib.pyplot as plt
import numpy as np

from rl import load_policy
from validation.evaluate import evaluation_subjects, policy_env_kwargs
from validation.metrics import naturalness_terms, summarize
from validation.protocol import SHIPPED_POLICY, THESIS_POLICY, run_protocol

subjects = evaluation_subjects()["shoulder-bent"][:2]
runs = {
    label: run_protocol(
        load_policy(path),
        subjects,
        "shoulder-bent",
        "G1",
        env_kwargs=policy_env_kwargs(path),
        progress=False,
    )
    for label, path in (("thesis's agent", THESIS_POLICY), ("human-like agent", SHIPPED_POLICY))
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
# One subject, the first two minutes; the grey bands are the rests. The thesis's agent holds
# its elbow against the stop at 150° of flexion while resting, the hand near the shoulder and
# ready for the next target: its reward pays nothing for a relaxed arm, and a folded forearm
# costs it nothing. The human-like agent pays for every joint's torque, so between pointing
# periods it lets the arm down, within a few seconds here, and hang straight, as the recorded
# person does (elbow 19°, arm 9° from hanging: :doc:`/humanlike`).

fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, layout="constrained")
for (label, result), color in zip(runs.items(), ("tab:orange", "tab:blue"), strict=True):
    run = result[0]
    flexion, arm_angle = angles(run.record)
    keep = run.time <= 120.0
    axes[0].plot(run.time[keep], flexion[keep], color=color, lw=1, label=label)
    axes[1].plot(run.time[keep], arm_angle[keep], color=color, lw=1, label=label)
resting = runs["thesis's agent"][0].record.resting
time = runs["thesis's agent"][0].time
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
# The four terms for these two subjects, and η. As in the thesis, :math:`v_A` is the resting
# arm's segment speed over the largest among every agent compared (here these four).

v_max = max(summarize([r.record for r in result]).rest_speed_max for result in runs.values())
print(f"v_max = {v_max:.3f} m/s")
for label, result in runs.items():
    summary = summarize([r.record for r in result], v_max=v_max)
    terms = [naturalness_terms(r.record) for r in result]
    shown = ", ".join(
        f"{k} {np.median([t[k] for t in terms]):.2f}" for k in ("d_E", "phi_E", "phi_A")
    )
    print(
        f"{label:>17}: {shown}, v_A {summary.v_A:.2f}; eta {summary.naturalness:.2f}, "
        f"hit rate {summary.hit_rate:.2f}"
    )
