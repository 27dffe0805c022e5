"""
How tiring is it? The Borg CR10 study without people
=====================================================

Jang et al. (CHI 2017) asked 24 people to point at targets in mid-air for four 60 s periods and
rate their exertion on the Borg CR10 scale, in four conditions: targets at shoulder height (H) or
waist height (L), with rest group G1 (rests of 20, 5, 15, 10 s) or G2 (5, 10, 20, 15 s).

Here the same study runs on virtual subjects drawn from the thesis's agent distribution. Each
performs the task with the shipped trained policy; the shoulder torque of its simulated motion
drives one 3CC-r on :math:`\\lVert T\\rVert / T_{max}`, and Borg CR10 = 0.3 :math:`M_F`.
``python -m validation borg-study`` (the package's main job, ``make demo``) runs it with all 24
subjects and writes ``report.html``, one self-contained page with the figures embedded, every
code defined, the policy's file, SHA-256 and training revision, and the ratings with their
spread (SD and 95 % confidence interval of the mean beside min and max); this page uses four
subjects to build quickly.
"""

from rl import load_policy
from validation.borg_study import format_table, plot_study, run_study
from validation.evaluate import policy_env_kwargs
from validation.protocol import SHIPPED_POLICY

policy = load_policy(SHIPPED_POLICY)
study = run_study(
    policy, n_male=3, n_female=1, env_kwargs=policy_env_kwargs(SHIPPED_POLICY), progress=False
)
fig = plot_study(study)
print(format_table(study.table()))
for check, holds in study.checks().items():
    print(f"{'holds' if holds else 'does not hold'}: {check}")

# %%
# The band is the range over the subjects, the line their mean; the dots mark the end of each
# pointing period, where Jang et al. collected their ratings. The scale ends at 10, "extremely
# strong"; the model's estimate 0.3 M_F does not, so anything above 10 (the grey band) is no
# rating a person could give but a sign that the model or the policy is outside its range.
# :func:`validation.borg_scale.describe` marks such a value wherever the study prints one:

from validation import borg_scale

print(borg_scale.describe(6.01), "|", borg_scale.describe(23.7))

# %%
# Given observed ratings as a CSV
# (``condition, period, borg_mean[, borg_min, borg_max]``), ``--ground-truth`` adds them to the
# figure and reports the RMSE per condition.

# %%
# Real motion beside the simulated agent
# --------------------------------------
# Jang et al. released one participant's Kinect recording. :mod:`arm.mocap` turns it into a
# shoulder torque and, through the same 3CC-r and Borg mapping, into a rating over time; beside
# it the agent performs the matching task (the recording's zone, pointing periods and rests),
# once with the participant's body and once as the thesis's average man. The participant
# (71.1 kg, short arms) is outside the population the agent was trained on, and with that body
# the policy holds the arm lower than he did; the average man, inside it, loads the shoulder
# much as the person did. Both let the arm hang during the rests, as the person does.

from validation.recorded import compare_with_recording, default_recording

recording = default_recording()
if recording is not None:
    comparison = compare_with_recording(
        policy, recording, env_kwargs=policy_env_kwargs(SHIPPED_POLICY), progress=False
    )
    comparison.figure()
    print(f"recorded: final Borg CR10 {borg_scale.describe(comparison.recorded_borg[-1])}")
    for agent in comparison.agents:
        print(f"{agent.label}: final Borg CR10 {borg_scale.describe(agent.borg[-1])}")

# %%
# The torque panel draws each trace as its median and interquartile range per two target
# presentations (an agent's torque changes with every new target, and drawn raw it hides the
# person's steady hold); the raw maxima above its range are named on it. The middle panel shows
# a few seconds raw: the average man's agent holds about what the person holds, while with the
# participant's body it holds less, and its rating stays below the person's
# (:doc:`/layouts`: one agent trained for every body, the generalist, matches him).

# %%
# The rest groups, by the fatigue model alone
# -------------------------------------------
# Jang et al.'s people found G2 more tiring than G1. Hold the shoulder's load steady, with no
# agent at all, and ask the model (:func:`validation.borg_study.steady_load_ratings`): after
# the second and third periods G2, which has rested less, is the more tired, but at the end of
# the fourth G1 is, at every load, because G2 rests 20 s just before its last period and G1
# 15 s, and the 3CC-r's recovery makes the latest rest count most. An agent that loads its
# shoulder alike in both groups cannot order them as people did at the last period. A load
# held at rest (the human-like agent's is about 4 % of its MVT) narrows G1's lead there, and
# after the second period it already rates G1, with its longer rest at that load, the more
# tiring.

import matplotlib.pyplot as plt
import numpy as np

from validation.borg_study import steady_load_ratings

loads = np.linspace(5.0, 40.0, 15)
fig, (per_period, last) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
for group, style in (("G1", "-o"), ("G2", "--s")):
    ratings = steady_load_ratings(group, 10.0)
    per_period.plot(range(1, 5), ratings, style, label=f"{group}, 10 %MVC, nothing at rest")
for rest, colour in ((0.0, "tab:blue"), (2.0, "tab:orange"), (4.0, "tab:green")):
    lead = [
        steady_load_ratings("G2", x, rest)[-1] - steady_load_ratings("G1", x, rest)[-1]
        for x in loads
    ]
    last.plot(loads, lead, color=colour, label=f"{rest:.0f} %MVC at rest")
last.axhline(0.0, color="k", lw=0.8)
per_period.set(xlabel="pointing period", ylabel="Borg CR10 at its end", xticks=range(1, 5))
last.set(
    xlabel="load while pointing (%MVC)",
    ylabel="G2 - G1 at the end of period 4",
    title="Below zero: G1 rated the more tiring",
)
for ax in (per_period, last):
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
print("G1", np.round(steady_load_ratings("G1", 10.0), 2))
print("G2", np.round(steady_load_ratings("G2", 10.0), 2))
