"""
Which menu placement tires less?
================================

A VR designer has a floating menu of six buttons and two places for it: at eye height, where
it is easy to see, or lowered to the chest, where the arm hangs lower. Which one tires the
shoulder less over five minutes of use, for whom, and is the difference larger than the
differences between people?

Both placements ship as layout files (:doc:`/layouts`), written relative to the eyes so that
each person gets the menu at their own eye height. Twelve virtual subjects of the thesis's
population perform both with the shipped generalist agent (trained over bodies and targets
anywhere in reach, the layout command's agent); the shoulder torque of the simulated motion
gives a Borg CR10 estimate over time. The command line does the same with ``python -m
validation layout vr-menu-eye.json vr-menu-chest.json --population thesis:12 --out results``
and writes a report.
"""

from pathlib import Path

import validation
from arm.population import parse_population
from rl import load_policy
from rl.layout import TrainingRegion, check_layout, read_layout
from validation.evaluate import policy_env_kwargs
from validation.layout_study import (
    paired_comparison,
    plot_borg,
    plot_effort_map,
    ranking,
    run_layout,
)
from validation.protocol import GENERALIST_POLICY

shipped = Path(validation.__file__).parent / "layouts"
eye = read_layout(shipped / "vr-menu-eye.json")
chest = read_layout(shipped / "vr-menu-chest.json")
people = parse_population("thesis:12")
env_kwargs = policy_env_kwargs(GENERALIST_POLICY)

# %%
# Checks before any number
# ------------------------
# Every button must be within every person's reach and inside the region the agent was
# trained on, and every body like the bodies it was trained with; otherwise the numbers would
# be extrapolations. The generalist learnt with men and women of 1.45-2.00 m and 40-120 kg, so
# a population of mixed stature passes, and a person taller than that is refused by the
# command unless ``--allow-outside`` is given.

region = TrainingRegion.from_env_kwargs(env_kwargs)
for layout in (eye, chest):
    problems = check_layout(layout, people, region)
    print(f"{layout.name}, the thesis's people: {len(problems)} problems")
mixed = parse_population("male:0.5,stature=p10-p90,mass=p10-p90,n=12,seed=1")
print(f"{eye.name}, people of mixed stature: {len(check_layout(eye, mixed, region))} problems")
tall = parse_population("male:1,stature=2.05,mass=95,n=1")
problems = check_layout(eye, tall, region)
print(f"{eye.name}, a man of 2.05 m: {len(problems)} problem(s), e.g.")
print(problems[0].message)

# %%
# Both placements, the same people
# --------------------------------

policy = load_policy(GENERALIST_POLICY)
results = [
    run_layout(policy, layout, people, env_kwargs=env_kwargs, progress=False)
    for layout in (eye, chest)
]
fig = plot_borg(results)

# %%
# The band is the range over the twelve people, the line their mean. The effort map shows
# where the load comes from: each button where the person sees it (for the population's
# median stature), coloured by the mean shoulder load while it is lit.

fig = plot_effort_map(results)

# %%
# Ranked, and compared person by person
# -------------------------------------
# The ranking's interval is a bootstrap interval of the mean over people; the paired
# comparison takes each person's difference between the two placements, which removes what
# the people differ in from the comparison.

for row in ranking(results):
    print(
        f"{row['rank']}. {row['layout']}: Borg CR10 {row['borg_mean']:.2f} "
        f"[{row['borg_mean_ci_low']:.2f}, {row['borg_mean_ci_high']:.2f}], "
        f"people {row['borg_p5']:.2f} to {row['borg_p95']:.2f}"
    )
pair = paired_comparison(*results)
print(
    f"eye - chest: {pair['mean_difference']:+.2f} [{pair['t_low']:+.2f}, {pair['t_high']:+.2f}]"
    f" (more tiring for {pair['share_a_more']:.0%} of the people): {pair['verdict']}"
)

# %%
# These are predictions of a simulated user (not ratings of people): it lets its arm hang in
# the rests but moves faster than the recorded person (movements of 0.55 s against his 0.72 s,
# onset to stop, by the same code; peak speed 1.5 against 0.5 m/s), misses more small and
# high targets than people do (:ref:`generalist`), and only the shoulder enters the Borg
# estimate.
