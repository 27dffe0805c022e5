"""
Does the simulated user move like a person?
===========================================

A fatigue prediction is only as good as the motion behind it: the shoulder torque of a
simulated user drives the 3CC-r model, so the user must move and rest as a person does.
:mod:`validation.kinematics` measures a recorded person and a simulated agent with the same
code: per movement the movement time, the peak speed, the peak-to-mean speed ratio (minimum
jerk: 1.875), the path over the straight distance; over pointing the shoulder torque and its
rate of change; over rests the elbow flexion and how still the arm is.

Here the shipped policy (the human-like user, the environment's default) meets the person of
Jang et al.'s Kinect recording (shipped with the package, :func:`arm.data.jang2017_path`), as
``python -m validation humanlike`` does with ten agents per zone; this page uses four agents in
two zones to build quickly. The :doc:`/humanlike` page defines every measure, and
:doc:`/pointing_agent` compares it with the thesis's agent.
"""

from rl import load_policy
from validation.evaluate import policy_env_kwargs
from validation.humanlike import run_humanlike
from validation.protocol import SHIPPED_POLICY
from validation.recorded import default_recording

recording = default_recording()
if recording is None:
    raise SystemExit("this example needs Jang et al.'s recording (arm.data), missing here")
result = run_humanlike(
    load_policy(SHIPPED_POLICY),
    recording,
    env_kwargs=policy_env_kwargs(SHIPPED_POLICY),
    agents=4,
    zones=("shoulder-bent", "waist-straight"),
    progress=False,
)

# %%
# Speed profiles
# --------------
# The person's movements (black) last about 0.7 s and peak near 0.5 m/s, close to the
# bell of minimum jerk though flatter (the 0.15 m/s threshold cuts the slow ends). The agent's
# movements have the bell's shape, peak a little before their middle and last about 0.6 s from
# onset to stop, at about 1.0 m/s, twice the person's speed (the thesis's agent peaks at 8 m/s; the
# first stage of the agent's training, alone, at 1.3: :doc:`/pointing_agent` says why a
# second stage at a higher torque-change cost is what slows it).

fig = result.speed_figure()

# %%
# Shoulder torque on the matching task
# ------------------------------------
# The agent does the recorded person's task (zone, pointing and rest periods). As the thesis's
# average man its median torque is near the person's and its largest far below the MVT. The
# torque the simulation applies changes faster than the person's (a median rate under three
# times his, against twenty times for the thesis's agent), most of it the motor noise of each
# control step; estimated from the agent's positions as the person's is (the cyan trace), it
# changes at less than twice his rate. With the participant's own body (lighter, shorter
# arms, outside the agent's training population) it holds the arm a little lower: the
# generalist (:ref:`generalist`) holds it as the person did.

fig = result.torque_figure()

# %%
# The table
# ---------
# Every measure beside the person's, with the goal of issue #11 where it sets one.

print(result.markdown())
