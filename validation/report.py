"""A short Markdown report of the Borg study, written beside its table and figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arm import Anthropometry
from threecc._io import atomic_path
from validation.recorded import PARTICIPANT


def write_report(path: Path, study, rows, checks, errors, comparison, files) -> Path:
    """Write ``report.md``: what was run, the predicted ratings, the checks, the figures."""
    lines = [
        "# In-silico Borg CR10 study",
        "",
        "Jang et al.'s (2017) four conditions reproduced without people: virtual subjects "
        "drawn from the thesis's agent distribution perform the pointing task with the trained "
        "policy; the shoulder torque of their simulated motion drives one 3CC-r (thesis "
        "parameters) on ||T|| / T_max, and Borg CR10 = 0.3 M_F.",
        "",
        f"Subjects per condition: {next(iter(study.results.values())).borg.shape[0]}.",
        "",
        "## Predicted Borg CR10 at the end of each pointing period",
        "",
        "| condition | period | mean | min | max |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['condition']} | {r['period']} | {r['borg_mean']:.2f} | {r['borg_min']:.2f} | "
        f"{r['borg_max']:.2f} |"
        for r in rows
    ]
    lines += ["", "## The thesis's expectations", ""]
    lines += [f"- {'✔' if ok else '✘'} {name}" for name, ok in checks.items()]
    if errors:
        lines += ["", "## Error to the observed ratings", ""]
        lines += [f"- RMSE {name}: {value:.2f}" for name, value in errors.items()]
    else:
        lines += ["", "No observed ratings were given (`--ground-truth`), so no RMSE is reported."]
    if comparison is not None:
        recorded = comparison.recorded_torque
        lines += [
            "",
            "## Real motion beside the simulated agent",
            "",
            "Jang et al.'s Kinect recording through `arm.mocap`, and the agent on the matching "
            f"task (zone {comparison.zone.height:+.2f} m, {comparison.zone.distance:.2f} m; "
            "pointing periods "
            f"{', '.join(f'{p:.0f}' for p in comparison.schedule.pointing)} s, rests "
            f"{', '.join(f'{p:.0f}' for p in comparison.schedule.rests)} s). Final Borg CR10: "
            f"{float(comparison.recorded_borg[-1]):.2f} recorded.",
            "",
        ]
        lines += [
            f"- {agent.label}: final Borg CR10 {float(agent.borg[-1]):.2f}; median shoulder "
            f"torque simulated / recorded = {np.median(agent.torque) / np.median(recorded):.2f}; "
            f"{np.mean(agent.torque > agent.shoulder_mvt):.1%} of the samples above its "
            f"shoulder MVT ({agent.shoulder_mvt:.1f} N·m)"
            for agent in comparison.agents
        ]
        average = Anthropometry.thesis("male")
        lines += [
            "",
            f"The participant ({PARTICIPANT['body_mass']} kg, upper arm {PARTICIPANT['upper_arm']} "
            f"m, lower arm {PARTICIPANT['lower_arm']} m) is outside the population the agent was "
            f"trained on (body mass N({average.body_mass:g} kg, 1 kg), upper arm "
            f"{average.upper_arm.length:g} m, lower arm {average.lower_arm.length:g} m); the "
            "thesis's average man is inside it.",
        ]
    lines += ["", "## Files", ""] + [f"- `{name}`" for name in files] + [""]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines), encoding="utf-8")
    return path
