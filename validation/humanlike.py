"""Does the simulated user move like a person? The policy beside Jang et al.'s recorded person.

``python -m validation humanlike --policy P --out DIR`` measures, with the one code of
:mod:`validation.kinematics` for both:

- **the person**: Jang et al.'s Kinect recording (shipped as :func:`arm.data.jang2017_path`, a 300 s
  mid-air pointing task) through :mod:`arm.mocap` with the participant's anthropometry
  (:func:`validation.recorded.participant`);
- **the agent on the protocol**: the thesis's average man (:meth:`arm.Anthropometry.thesis`),
  `agents` copies that differ in their initial posture, on protocol G1 (switch time 1.3 s,
  ID 2) in each evaluation zone;
- **the agent on the matching task** of the recording (:func:`validation.recorded.matching_task`:
  the person's zone and pointing and rest periods), as the average man and with the
  participant's own body, for the shoulder torque beside the person's;
- **Fitts' law**: the agent at four indices of difficulty (:data:`FITTS_CONDITIONS`), movement
  time from target switch to first hit, ``MT = a + b·ID`` by least squares.

It writes ``humanlike.csv`` and ``humanlike.md`` (each measure for person and agent, the goal of
issue #11 and whether it is met), ``kinematics.csv`` (every measure per source and zone),
``fitts.csv``, and the figures ``speed_profiles.png``, ``torque.png``, ``fitts.png`` and
``rest_postures.png``. Nothing is written until everything is computed.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arm import Anthropometry, mocap
from rl import Schedule
from rl.progress import progress_bar
from threecc.command_line import UsageError, check_output_folder, json_object
from validation import kinematics as K
from validation.command_line import add_policy_argument, load_policy_or_fail
from validation.metrics import (
    Record,
    Summary,
    naturalness_terms,
    presentations,
    rest_speeds,
    summarize,
    time_to_reach,
)
from validation.protocol import ZONES, Policy, run_protocol
from validation.recorded import default_recording, matching_task, participant
from validation.report import csv_text, png_bytes, write_file_set

#: ``(amplitude, target width)`` in m of the Fitts study: IDs log2(A/W + 1) of 1, 2, 3 and 4
#: bits, amplitudes within the training task's 0.30 m give or take 0.15 m.
FITTS_CONDITIONS = ((0.20, 0.20), (0.30, 0.10), (0.35, 0.05), (0.45, 0.03))
#: Pointing time per condition of the Fitts study, s (15 presentations at 1.3 s).
FITTS_POINTING = 20.0
#: Agents per zone on the protocol.
DEFAULT_AGENTS = 10
#: Normalised time grid of the speed profiles.
PROFILE_POINTS = 101
SEED = 11


# ------------------------------------------------------------------------------ Fitts' law


@dataclass(frozen=True)
class FittsStudy:
    """Median movement time per index of difficulty and the fit ``MT = a + b·ID``.

    Attributes
    ----------
    amplitude, width, index : ndarray, shape (k,)
        m, m, bits.
    movement_time : ndarray, shape (k,)
        Median over the reached presentations of all agents, target switch to first hit, s.
    quartiles : ndarray, shape (k, 2)
        Its 25th and 75th percentiles, s.
    hit_rate : ndarray, shape (k,)
    fit : kinematics.FittsFit
    dt : float
        Control period, s (movement times are its multiples).
    """

    amplitude: np.ndarray
    width: np.ndarray
    index: np.ndarray
    movement_time: np.ndarray
    quartiles: np.ndarray
    hit_rate: np.ndarray
    fit: K.FittsFit
    dt: float

    def rows(self) -> list[dict[str, float]]:
        return [
            {
                "amplitude_m": float(a),
                "width_m": float(w),
                "id_bits": float(i),
                "movement_time_s": float(mt),
                "mt_q25_s": float(q[0]),
                "mt_q75_s": float(q[1]),
                "hit_rate": float(h),
            }
            for a, w, i, mt, q, h in zip(
                self.amplitude,
                self.width,
                self.index,
                self.movement_time,
                self.quartiles,
                self.hit_rate,
                strict=True,
            )
        ]


def fitts_study(
    policy: Policy,
    subjects: Sequence[Anthropometry],
    *,
    conditions: Sequence[tuple[float, float]] = FITTS_CONDITIONS,
    zone: str = "shoulder-bent",
    env_kwargs: dict | None = None,
    pointing: float = FITTS_POINTING,
    seed: int = SEED,
    progress: bool = False,
) -> FittsStudy:
    """Run `policy` at each ``(amplitude, width)`` of `conditions` and fit Fitts' law.

    Each condition is one pointing period of `pointing` seconds at the protocol's switch time
    (1.3 s) in `zone`, with the environment's ``amplitude`` and ``target_width`` set. The
    movement time of a presentation is from the switch to its first hit
    (:func:`validation.metrics.time_to_reach`); presentations never reached are left out of
    the median and counted in the hit rate. The fit needs the medians of at least two IDs;
    with fewer (a policy that does not point) its ``a``, ``b`` and R² are NaN.

    Raises
    ------
    ValueError
        For fewer than two conditions.
    """
    if len(conditions) < 2:
        raise ValueError("Fitts' law needs at least two (amplitude, width) conditions")
    schedule = Schedule(pointing=(pointing,), rests=())
    medians, quartiles, rates = [], [], []
    for amplitude, width in conditions:
        kwargs = {**(env_kwargs or {}), "amplitude": amplitude, "target_width": width}
        runs = run_protocol(
            policy, subjects, zone, schedule, env_kwargs=kwargs, seed=seed, progress=progress
        )
        times, reached = [], []
        for run in runs:
            record = run.record
            t = time_to_reach(record)
            hit = np.array([record.hit[a:b].any() for a, b in presentations(record)])
            times.append(t[hit])
            reached.append(hit)
        times = np.concatenate(times)
        rates.append(float(np.mean(np.concatenate(reached))))
        medians.append(float(np.median(times)) if times.size else np.nan)
        quartiles.append(np.percentile(times, [25, 75]) if times.size else [np.nan, np.nan])
    amplitude, width = (np.array(c, dtype=float) for c in zip(*conditions, strict=True))
    index = K.index_of_difficulty(amplitude, width)
    medians = np.array(medians)
    ok = np.isfinite(medians)
    # A policy that reaches targets at fewer than two IDs has no Fitts' law to fit: NaN, which
    # fails the goals, rather than no report at all.
    nan = float("nan")
    fit = K.fit_fitts(index[ok], medians[ok]) if ok.sum() >= 2 else K.FittsFit(nan, nan, nan)
    return FittsStudy(
        amplitude=amplitude,
        width=width,
        index=index,
        movement_time=medians,
        quartiles=np.array(quartiles, dtype=float),
        hit_rate=np.array(rates),
        fit=fit,
        dt=float(runs[0].record.dt),
    )


# ------------------------------------------------------------------------------ the study


@dataclass(frozen=True)
class Source:
    """One source's motions and their measures (:func:`kinematics.measure`)."""

    label: str
    motions: list[K.Motion]
    kinematics: K.Kinematics

    @classmethod
    def of(cls, label: str, motions: Sequence[K.Motion]) -> Source:
        return cls(label, list(motions), K.measure(motions, label))

    def movements(self, kind: str) -> list[tuple[K.Motion, K.Movement]]:
        """``(motion, movement)`` pairs, ``kind`` ``"onset"`` or ``"switch"``."""
        find = K.onset_movements if kind == "onset" else K.switch_movements
        return [(m, move) for m in self.motions for move in K.measure_movements(m, find(m))]


def goal_met(x: float, low: float, high: float) -> bool:
    """Whether `x` lies in ``[low, high]``, to the rounding of sample-time differences.

    Durations are differences of sample times, and eight steps of ``numpy.arange(0, 300,
    0.05)`` can differ by ``0.39999999999997726``: a bound met but for a relative 1e-9 is met.
    NaN meets nothing.
    """
    slack = 1e-9 * max(1.0, abs(low), abs(high))
    return bool(np.isfinite(x) and low - slack <= x <= high + slack)


@dataclass(frozen=True)
class HumanLike:
    """Everything ``python -m validation humanlike`` measures (see the module docstring).

    Attributes
    ----------
    person : Source
        The recorded person.
    zones : dict of str to Source
        The agent on the protocol, per zone.
    agent : Source
        The agent pooled over the zones.
    agent_low_passed : Source
        The same motions measured as the person's are: velocities low-passed and the shoulder
        torque estimated from the positions (:func:`kinematics.motion_from_record` with
        ``smoothing`` and ``body``): what a motion-capture system would see.
    naturalness : Summary
        The thesis's η of the agent over all zones (its ``v_max`` stated).
    person_naturalness : dict
        ``d_E``, ``phi_E``, ``phi_A`` and ``rest_speed`` of the person, by the same functions.
    matching : dict of str to Source
        The agent on the matching task: ``"average man"`` and ``"participant"``.
    matching_low_passed : dict of str to Source
        The same motions measured as the person's: velocities low-passed and the shoulder
        torque estimated from the positions with the body (:func:`kinematics.motion_from_record`
        with ``smoothing`` and ``body``).
    shoulder_mvt : dict of str to float
        The shoulder MVT (N·m) of each body of `matching`.
    fitts : FittsStudy
    """

    person: Source
    zones: dict[str, Source]
    agent: Source
    agent_low_passed: Source
    naturalness: Summary
    person_naturalness: dict[str, float]
    matching: dict[str, Source]
    matching_low_passed: dict[str, Source]
    shoulder_mvt: dict[str, float]
    fitts: FittsStudy

    # ------------------------------------------------------------------ table
    def table(self) -> list[dict[str, object]]:
        """Rows ``measure, unit, person, agent, goal, pass`` (pass empty where no goal)."""
        p = self.person.kinematics.table()
        a = self.agent.kinematics.table()
        s = self.agent_low_passed.kinematics.table()
        avg = self.matching["average man"].kinematics.pointing_torque
        avg_seen = self.matching_low_passed["average man"].kinematics.pointing_torque
        own = self.matching["participant"].kinematics.pointing_torque
        person_torque = self.person.kinematics.pointing_torque
        mvt = self.shoulder_mvt["average man"]
        rows: list[dict[str, object]] = []

        def add(measure, unit, person, agent, goal="", ok=None):
            rows.append(
                {
                    "measure": measure,
                    "unit": unit,
                    "person": _number(person),
                    "agent": _number(agent),
                    "goal": goal,
                    "pass": "" if ok is None else ("pass" if ok else "FAIL"),
                }
            )

        peak = p["onset_peak_speed_m_s"]
        add(
            "hit rate (protocol, switch 1.3 s)",
            "",
            None,
            a["hit_fraction"],
            ">= 0.9",
            a["hit_fraction"] >= 0.9,
        )
        mt = a["switch_duration_s"]
        add(
            "movement time: person onset to stop; agent switch to hit (ID 2)",
            "s",
            p["onset_duration_s"],
            mt,
            "0.4-1.0",
            goal_met(mt, 0.4, 1.0),
        )
        add(
            "movement time, onset to stop (both)", "s", p["onset_duration_s"], a["onset_duration_s"]
        )
        add(
            "movements, onset to stop (>15 cm at 0.15 m/s)",
            "count",
            p["onset_movements"],
            a["onset_movements"],
        )
        # The peak speed is judged on the agent measured as the person is (velocities
        # low-passed by the recording's filter), the exact value shown beside it; the torque
        # rate and the resting speed are judged both ways.
        goal = f"{0.5 * peak:.2f}-{2 * peak:.2f} (0.5-2x person)"
        v = s["switch_peak_speed_m_s"]
        add(
            "peak speed, switch to hit (low-passed as the person's); person onset to stop",
            "m/s",
            peak,
            v,
            goal,
            goal_met(v, 0.5 * peak, 2 * peak),
        )
        add(
            "peak speed, switch to hit (exact); person onset to stop",
            "m/s",
            peak,
            a["switch_peak_speed_m_s"],
            f"({goal})",
        )
        add(
            "peak / mean speed (minimum jerk 1.875)",
            "",
            p["onset_peak_to_mean"],
            a["switch_peak_to_mean"],
        )
        add(
            "time of peak speed / movement time (minimum jerk 0.5)",
            "",
            p["onset_peak_time"],
            a["switch_peak_time"],
        )
        ratio = a["switch_path_ratio"]
        add(
            "path length / straight distance",
            "",
            p["onset_path_ratio"],
            ratio,
            "<= 1.3",
            ratio <= 1.3,
        )
        add("submovements per movement", "count", p["onset_submovements"], a["switch_submovements"])
        add("movement distance", "m", p["onset_distance_m"], a["switch_distance_m"])
        f = self.fitts.fit
        add("Fitts slope b (MT = a + b ID)", "s/bit", None, f.b, "> 0", f.b > 0)
        add("Fitts R^2", "", None, f.r2, ">= 0.9", f.r2 >= 0.9)
        add("Fitts intercept a", "s", None, f.a)
        add(
            "shoulder torque while pointing, median (protocol)",
            "N·m",
            person_torque.median,
            a["torque_median_Nm"],
        )
        add(
            "torque rate while pointing, median (protocol)",
            "N·m/s",
            person_torque.rate_median,
            a["torque_rate_median_Nm_s"],
        )
        low, high = 0.8 * person_torque.median, 1.25 * person_torque.median
        add(
            "matching task, average man: torque median",
            "N·m",
            person_torque.median,
            avg.median,
            f"{low:.1f}-{high:.1f} (0.8-1.25x person)",
            goal_met(avg.median, low, high),
        )
        limit = 3 * person_torque.rate_median
        add(
            "matching task, average man: torque rate median, from the positions as the "
            "person's (arm.mocap, 0.3 s window)",
            "N·m/s",
            person_torque.rate_median,
            avg_seen.rate_median,
            f"<= {limit:.1f} (3x person)",
            avg_seen.rate_median <= limit,
        )
        # Also the torque applied, the load the arm bears: a policy that chatters at the
        # control rate changes it fast while its smoothed positions barely show it (the
        # thesis's agent: 89 N·m/s applied, 2 from its positions).
        add(
            "matching task, average man: torque rate median, applied (with the motor noise "
            "of every control step)",
            "N·m/s",
            person_torque.rate_median,
            avg.rate_median,
            f"<= {limit:.1f} (3x person)",
            avg.rate_median <= limit,
        )
        add(
            "matching task, average man: torque max",
            "N·m",
            person_torque.max,
            avg.max,
            f"<= {mvt:.1f} (shoulder MVT)",
            avg.max <= mvt,
        )
        add(
            "matching task, average man: torque rate max",
            "N·m/s",
            person_torque.rate_max,
            avg.rate_max,
        )
        add(
            "matching task, participant's body: torque median",
            "N·m",
            person_torque.median,
            own.median,
        )
        add(
            "matching task, participant's body: torque rate median",
            "N·m/s",
            person_torque.rate_median,
            own.rate_median,
        )
        add(
            "matching task, participant's body: torque max",
            "N·m",
            person_torque.max,
            own.max,
            f"(shoulder MVT {self.shoulder_mvt['participant']:.1f})",
        )
        flex = a["rest_elbow_flexion_deg"]
        add(
            "rest: elbow flexion, median",
            "deg",
            p["rest_elbow_flexion_deg"],
            flex,
            "<= 30",
            flex <= 30,
        )
        add(
            "rest: arm angle from hanging, median",
            "deg",
            p["rest_arm_angle_deg"],
            a["rest_arm_angle_deg"],
        )
        add("rest: shoulder torque, median", "N·m", p["rest_torque_Nm"], a["rest_torque_Nm"])
        speed = s["rest_segment_speed_m_s"]
        add(
            "rest: mean segment speed (v_UA + v_LA)/2 (low-passed as the person's)",
            "m/s",
            p["rest_segment_speed_m_s"],
            speed,
            "<= 0.05",
            speed <= 0.05,
        )
        exact_speed = a["rest_segment_speed_m_s"]
        add(
            "rest: mean segment speed (v_UA + v_LA)/2 (exact)",
            "m/s",
            p["rest_segment_speed_m_s"],
            exact_speed,
            "<= 0.05",
            exact_speed <= 0.05,
        )
        n, pn = self.naturalness, self.person_naturalness
        add("d_E (pointing; thesis eq. 5.2-5.3)", "", pn["d_E"], n.d_E)
        add("phi_E (rest; eq. 5.4)", "", pn["phi_E"], n.phi_E)
        add("phi_A (rest; eq. 5.5)", "", pn["phi_A"], n.phi_A)
        person_v_a = pn["rest_speed"] / n.v_max
        own = max(n.rest_speed_max, pn["rest_speed"])
        whose = "the largest of the agents' and the person's" if n.v_max == own else "given"
        add(f"v_A (rest; eq. 5.6, v_max = {n.v_max:.3g} m/s, {whose})", "", person_v_a, n.v_A)
        add(
            "eta = 4 - (d_E + phi_E + phi_A + v_A)",
            "",
            4.0 - (pn["d_E"] + pn["phi_E"] + pn["phi_A"] + person_v_a),
            n.naturalness,
            ">= 3.5",
            n.naturalness >= 3.5,
        )
        return rows

    def kinematics_rows(self) -> list[dict[str, object]]:
        """Every measure of :meth:`kinematics.Kinematics.table`, one row per source."""
        rows = [{"source": "person", **self.person.kinematics.table()}]
        for zone, src in self.zones.items():
            rows.append({"source": f"agent {zone}", **src.kinematics.table()})
        rows.append({"source": "agent, all zones", **self.agent.kinematics.table()})
        rows.append(
            {"source": "agent, all zones, low-passed", **self.agent_low_passed.kinematics.table()}
        )
        for label, src in self.matching.items():
            rows.append({"source": f"matching task, {label}", **src.kinematics.table()})
        for label, src in self.matching_low_passed.items():
            rows.append(
                {"source": f"matching task, {label}, as the person's", **src.kinematics.table()}
            )
        return rows

    def markdown(self) -> str:
        rows = self.table()
        lines = [
            "# Does the simulated user move like a person?",
            "",
            "Person: Jang et al.'s Kinect recording through arm.mocap. Agent: the thesis's "
            f"average man, protocol G1 in {', '.join(self.zones)}; goals of issue #11.",
            "",
            "| measure | unit | person | agent | goal | pass |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            lines.append(
                f"| {r['measure']} | {r['unit']} | {_text(r['person'])} | {_text(r['agent'])} "
                f"| {r['goal']} | {r['pass']} |"
            )
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ figures
    def speed_figure(self):
        """Speed profiles: in real time (log scale), and normalised in time and by the mean
        speed beside the minimum-jerk profile."""
        import matplotlib.pyplot as plt

        fig, (real, shape) = plt.subplots(1, 2, figsize=(10.5, 4.6), layout="constrained")
        tau = np.linspace(0.0, 1.0, PROFILE_POINTS)
        curves = [
            (self.person.movements("onset"), "0.15", "person, onset to stop (Kinect, 50 Hz)"),
            (self.agent.movements("switch"), "tab:blue", "agent, switch to hit (exact, 20 Hz)"),
            (
                self.agent_low_passed.movements("switch"),
                "tab:cyan",
                "agent, low-passed as the person's",
            ),
        ]
        for k, (pairs, color, label) in enumerate(curves):
            if not pairs:
                continue
            grid, profiles = _real_time_profiles(pairs)
            q25, q50, q75 = np.nanpercentile(profiles, [25, 50, 75], axis=0)
            real.fill_between(grid, q25, q75, color=color, alpha=0.2, lw=0)
            real.plot(grid, q50, color=color, lw=2, label=f"{label}, n = {len(pairs)}")
            if k == 2:  # its shape is the filter's, not the movement's
                continue
            normal = _profiles(pairs, tau)
            normal = normal / _mean_speed(normal)
            q25, q50, q75 = np.percentile(normal, [25, 50, 75], axis=0)
            shape.fill_between(tau, q25, q75, color=color, alpha=0.2, lw=0)
            shape.plot(tau, q50, color=color, lw=2)
        shape.plot(tau, 30 * tau**2 * (1 - tau) ** 2, "k--", lw=1.5, label="minimum jerk")
        real.set(
            xlabel="time from onset or switch (s)",
            ylabel="speed (m/s, log scale)",
            yscale="log",
            title="Speed over time: median, interquartile band",
        )
        shape.set(
            xlabel="time / movement time",
            ylabel="speed / mean speed",
            xlim=(0, 1),
            ylim=(0, None),
            title="Shape (minimum jerk: peak 1.875 at 0.5)",
        )
        for ax in (real, shape):
            ax.grid(alpha=0.3)
        real.set_xlim(0, None)
        real.legend(fontsize="x-small", loc="lower center")
        shape.legend(fontsize="small", loc="upper right")
        return fig

    def torque_figure(self, zoom: float = 12.0):
        """Shoulder torque on the matching task: 1 s bands over the task, and a zoom."""
        import matplotlib.pyplot as plt

        fig, (full, near) = plt.subplots(2, 1, figsize=(10, 6.5), layout="constrained")
        series = [("person (Kinect, arm.mocap)", self.person.motions[0], "0.15")]
        colors = {"average man": "tab:blue", "participant": "tab:orange"}
        for label, src in self.matching.items():
            series.append((f"agent, {label}'s body", src.motions[0], colors[label]))
        seen = self.matching_low_passed["average man"].motions[0]
        series.append(
            ("agent, average man's body, from its positions as the person's", seen, "tab:cyan")
        )
        person = self.person.motions[0]
        pointing = ~person.resting
        start = float(person.t[np.flatnonzero(pointing)[0]]) + 5.0
        for label, m, color in series:
            norm = np.linalg.norm(m.shoulder_torque, axis=1)
            centre, q25, q50, q75 = _bands(m.t, norm, 1.0)
            full.fill_between(centre, q25, q75, color=color, alpha=0.25, lw=0)
            full.plot(centre, q50, color=color, lw=1.2, label=label)
            keep = (m.t >= start) & (m.t <= start + zoom)
            near.plot(m.t[keep], norm[keep], color=color, lw=1.2, label=label)
        mvt = self.shoulder_mvt["average man"]
        full.axhline(mvt, color="tab:blue", ls=":", lw=1)
        full.text(
            0.995,
            mvt,
            "average man's shoulder MVT ",
            va="top",
            ha="right",
            fontsize="small",
            color="tab:blue",
            transform=full.get_yaxis_transform(),
        )
        full.axvspan(start, start + zoom, color="0.9", zorder=0)
        full.set(
            ylabel="||T|| (N·m)",
            xlabel="time (s)",
            title="Matching task: median and interquartile range over 1 s windows",
        )
        near.set(
            ylabel="||T|| (N·m)",
            xlabel="time (s)",
            title=f"Zoom: {zoom:.0f} s of pointing, every sample",
        )
        for ax in (full, near):
            ax.grid(alpha=0.3)
            ax.set_ylim(bottom=0)
        fig.legend(
            *full.get_legend_handles_labels(), loc="outside upper center", ncols=3, fontsize="small"
        )
        return fig

    def fitts_figure(self):
        import matplotlib.pyplot as plt

        f = self.fitts
        fig, ax = plt.subplots(figsize=(6, 5), layout="constrained")
        err = np.abs(f.quartiles.T - f.movement_time)
        ax.errorbar(
            f.index,
            f.movement_time,
            yerr=err,
            fmt="o",
            color="tab:blue",
            capsize=3,
            label="agent: median, interquartile range",
        )
        for x, y, a, w, h in zip(
            f.index, f.movement_time, f.amplitude, f.width, f.hit_rate, strict=True
        ):
            ax.annotate(
                f"A {a:.2f}, W {w:.2f} m, hits {h:.0%}",
                (x, y),
                textcoords="offset points",
                xytext=(8, -12),
                ha="left",
                fontsize="x-small",
            )
        grid = np.linspace(0, f.index.max() + 0.5, 50)
        if np.isfinite(f.fit.b):
            ax.plot(
                grid,
                f.fit.a + f.fit.b * grid,
                "k-",
                lw=1,
                label=f"MT = {f.fit.a:.3f} + {f.fit.b:.3f} ID, R² = {f.fit.r2:.2f}",
            )
        else:
            ax.plot([], [], " ", label="no fit: targets reached at fewer than two IDs")
        person = self.person.kinematics.table()["onset_duration_s"]
        ax.axhline(
            person,
            color="0.4",
            ls="--",
            lw=1,
            label=f"person's median movement time ({person:.2f} s, ID about 2)",
        )
        ax.set(
            xlabel="index of difficulty log2(A/W + 1) (bits)",
            ylabel="movement time, switch to hit (s)",
            title=f"Fitts' law (times are multiples of the {f.dt:.2f} s control period)",
            xlim=(0, f.index.max() + 0.5),
            ylim=(0, 1.15 * max([person, *f.quartiles[np.isfinite(f.quartiles)]])),
        )
        ax.title.set_fontsize("medium")
        ax.grid(alpha=0.3)
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", fontsize="small")
        return fig

    def rest_figure(self):
        """Median rest posture (shoulder, elbow, pointing point), side and front views."""
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(9, 5), layout="constrained")
        sources = [("person (Kinect hand)", self.person.motions, "0.1", 4, "-")]
        palette = plt.get_cmap("tab10")
        styles = ("-", "--", "-.", ":")
        for k, (zone, src) in enumerate(self.zones.items()):
            sources.append((f"agent, {zone}", src.motions, palette(k), 2, styles[k % 4]))
        for label, motions, color, width, style in sources:
            chains = [
                [np.zeros(3), np.median(m.elbow[m.resting], 0), np.median(m.tip[m.resting], 0)]
                for m in motions
                if np.any(m.resting)
            ]
            if not chains:
                continue
            # The median over the source's motions: one figure per source stays readable.
            chain = np.median(np.array(chains), axis=0)
            for ax, h in zip(axes, (0, 1), strict=True):
                ax.plot(
                    chain[:, h],
                    chain[:, 2],
                    style,
                    marker="o",
                    color=color,
                    lw=width,
                    ms=4,
                    label=label,
                )
        axes[0].set(xlabel="forward x (m)", ylabel="up z (m)", title="Side view")
        axes[1].set(xlabel="to the person's left, y (m)", title="Front view (facing the person)")
        for ax in axes:
            ax.plot(0, 0, "ks", ms=7)
            ax.set(xlim=(-0.6, 0.6), ylim=(-0.8, 0.4), aspect="equal")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize="small", loc="lower left")
        fig.suptitle("Rest posture: median over the rests and agents (shoulder at the square)")
        return fig


def _number(value):
    if value is None:
        return None
    return float(value)


def _text(value) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "—"
    return f"{value:.3g}"


def _profiles(pairs: Sequence[tuple[K.Motion, K.Movement]], tau) -> np.ndarray:
    """Speed of each movement resampled on normalised time `tau`, one row per movement."""
    out = []
    for m, move in pairs:
        t = m.t[move.start : move.stop + 1]
        s = m.speed[move.start : move.stop + 1]
        out.append(np.interp(tau, (t - t[0]) / (t[-1] - t[0]), s))
    return np.array(out).reshape(-1, len(tau))


def _real_time_profiles(pairs, step: float = 0.01):
    """Speeds on a common time grid from each movement's start (NaN after its end), up to
    the 90th percentile of the movement times."""
    durations = [m.t[mv.stop] - m.t[mv.start] for m, mv in pairs]
    grid = np.arange(0.0, np.percentile(durations, 90) + step, step)
    out = np.full((len(pairs), grid.size), np.nan)
    for row, (m, mv) in zip(out, pairs, strict=True):
        t = m.t[mv.start : mv.stop + 1] - m.t[mv.start]
        inside = grid <= t[-1]
        row[inside] = np.interp(grid[inside], t, m.speed[mv.start : mv.stop + 1])
    return grid, out


def _mean_speed(profiles: np.ndarray) -> np.ndarray:
    return np.trapezoid(profiles, dx=1.0 / (profiles.shape[1] - 1), axis=1)[:, None]


def _bands(t, values, width: float):
    edges = np.arange(t[0], t[-1] + width, width)
    index = np.digitize(t, edges) - 1
    centre, stats = [], []
    for k in range(len(edges) - 1):
        chunk = values[index == k]
        if chunk.size:
            centre.append(edges[k] + 0.5 * width)
            stats.append(np.percentile(chunk, [25, 50, 75]))
    stats = np.array(stats)
    return np.array(centre), stats[:, 0], stats[:, 1], stats[:, 2]


def run_humanlike(
    policy: Policy,
    recording: str | Path,
    *,
    env_kwargs: dict | None = None,
    agents: int = DEFAULT_AGENTS,
    zones: Sequence[str] = tuple(ZONES),
    fitts_conditions: Sequence[tuple[float, float]] = FITTS_CONDITIONS,
    v_max: float | None = None,
    progress: bool = True,
) -> HumanLike:
    """Measure `policy` and the recorded person (see the module docstring).

    Parameters
    ----------
    policy : callable
        ``policy(observations) -> actions`` (deterministic), e.g. :func:`rl.load_policy`'s.
    recording : str or Path
        A Jang et al. Kinect recording (:func:`arm.mocap.read_kinect_recording`).
    env_kwargs : dict, optional
        The environment options the policy was trained with.
    agents : int
        Copies of the thesis's average man per zone (they differ in their initial posture).
    zones : sequence of str
        Keys of :data:`validation.protocol.ZONES`.
    fitts_conditions : sequence of (amplitude, width)
        m; see :data:`FITTS_CONDITIONS`.
    v_max : float, optional
        Normaliser of ``v_A`` (m/s), for the agents and the person alike; default the largest
        resting ``v_UA + v_LA`` of everything compared, the agents measured and the person (the
        thesis's normalisation, eq. 5.6).
    progress : bool

    Raises
    ------
    ValueError
        For bad arguments, a recording that cannot be read or a `v_max` below a resting
        speed of the agents or of the person.
    """
    if isinstance(agents, bool) or not isinstance(agents, int) or agents < 1:
        raise ValueError(f"agents must be a positive integer, got {agents!r}")
    unknown = [z for z in zones if z not in ZONES]
    if unknown or not zones:
        raise ValueError(
            f"unknown zone {unknown[0] if unknown else ''!r}; known: {', '.join(ZONES)}"
        )
    try:
        data = mocap.read_kinect_recording(recording)
    except FileNotFoundError as error:
        raise ValueError(str(error)) from None
    body = participant()
    man = Anthropometry.thesis("male")
    stages = [*zones, "matching task", "Fitts"]
    bar = progress_bar(total=len(stages), desc="humanlike", disable=not progress)
    with bar:
        person = Source.of("person", [K.motion_from_recording(data, body)])
        terms = naturalness_terms(_person_record(person.motions[0]))
        if v_max is not None and not v_max >= terms["rest_speed"]:
            raise ValueError(
                f"v_max must be at least the person's resting segment speed "
                f"({terms['rest_speed']:.4g} m/s), got {v_max!r}"
            )
        records = {}
        for zone in zones:
            runs = run_protocol(
                policy,
                [man] * agents,
                zone,
                "G1",
                env_kwargs=env_kwargs,
                seed=SEED,
                progress=progress,  # its bars are nested: shown on a terminal only
            )
            records[zone] = [r.record for r in runs]
            bar.update(1)
        t = data.t - data.t[0]
        zone, schedule, start = matching_task(t, data.shoulder, data.hand, data.elbow)
        bodies = {"average man": man, "participant": body}
        runs = run_protocol(
            policy,
            list(bodies.values()),
            zone,
            schedule,
            env_kwargs=env_kwargs,
            seed=SEED,
            progress=progress,
        )
        matching, matching_low_passed = {}, {}
        for (label, b), run in zip(bodies.items(), runs, strict=True):
            # The agent starts rested where the person starts pointing.
            motion = K.motion_from_record(run.record, label)
            matching[label] = Source.of(label, [dataclasses.replace(motion, t=motion.t + start)])
            motion = K.motion_from_record(run.record, label, smoothing=K.SMOOTHING_WINDOW, body=b)
            matching_low_passed[label] = Source.of(
                label, [dataclasses.replace(motion, t=motion.t + start)]
            )
        bar.update(1)
        fitts = fitts_study(
            policy,
            [man] * agents,
            conditions=fitts_conditions,
            env_kwargs=env_kwargs,
            progress=progress,
        )
        bar.update(1)
    zone_sources = {
        z: Source.of(f"agent {z}", [K.motion_from_record(r) for r in rs])
        for z, rs in records.items()
    }
    every = [r for rs in records.values() for r in rs]
    low_passed = [K.motion_from_record(r, smoothing=K.SMOOTHING_WINDOW, body=man) for r in every]
    if v_max is None:
        v_max = max(float(rest_speeds(every).max()), terms["rest_speed"])
    return HumanLike(
        person=person,
        zones=zone_sources,
        agent=Source.of("agent", [m for src in zone_sources.values() for m in src.motions]),
        agent_low_passed=Source.of("agent, low-passed", low_passed),
        naturalness=summarize(every, v_max=v_max),
        person_naturalness=terms,
        matching=matching,
        matching_low_passed=matching_low_passed,
        shoulder_mvt={label: float(b.shoulder_mvt) for label, b in bodies.items()},
        fitts=fitts,
    )


def _person_record(motion: K.Motion):
    """A :class:`validation.metrics.Record` view of a recorded motion, for the naturalness
    terms (which read only positions, velocities and the rest flag)."""
    n = len(motion.t)
    return Record(
        dt=float(np.median(np.diff(motion.t))),
        switch_time=1.3,
        upper_arm=float(np.median(np.linalg.norm(motion.elbow, axis=1))),
        resting=motion.resting,
        hit=np.zeros(n, bool),
        distance=np.full(n, np.nan),
        target_index=np.zeros(n, int),
        elbow=motion.elbow,
        wrist=motion.wrist,
        fingertip=motion.tip,
        shoulder_torque=motion.shoulder_torque,
        fingertip_velocity=motion.tip_velocity,
        upper_arm_velocity=motion.upper_arm_velocity,
        lower_arm_velocity=motion.lower_arm_velocity,
        arm_com=motion.arm_com,
    )


def write_humanlike(result: HumanLike, out: str | Path) -> list[Path]:
    """Write the tables and figures into `out` (created if needed); returns the paths.

    Every figure is drawn before any file is written, and the files are written all or none
    (:func:`validation.report.write_file_set`).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    files = {
        "humanlike.csv": csv_text(result.table()),
        "humanlike.md": result.markdown(),
        "kinematics.csv": csv_text(result.kinematics_rows()),
        "fitts.csv": csv_text(result.fitts.rows()),
    }
    for name, draw in (
        ("speed_profiles.png", result.speed_figure),
        ("torque.png", result.torque_figure),
        ("fitts.png", result.fitts_figure),
        ("rest_postures.png", result.rest_figure),
    ):
        fig = draw()
        try:
            files[name] = png_bytes(fig, dpi=120)
        finally:
            plt.close(fig)
    return write_file_set(out, files)


# ------------------------------------------------------------------------------ command


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "humanlike", help="does the agent move like a person? kinematics beside Jang's recording"
    )
    add_policy_argument(parser)
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument(
        "--recording",
        type=Path,
        default=None,
        help="Jang et al. Kinect recording (default: the copy shipped with the package)",
    )
    parser.add_argument(
        "--agents", type=int, default=DEFAULT_AGENTS, help="average men per zone (default 10)"
    )
    parser.add_argument(
        "--zones", default=",".join(ZONES), help=f"comma-separated subset of {', '.join(ZONES)}"
    )
    parser.add_argument(
        "--v-max",
        type=float,
        default=None,
        help="normaliser of v_A in m/s (default: the largest resting speed of the agents "
        "measured and the person)",
    )
    parser.add_argument("--env-kwargs", type=json_object, help="JSON environment options")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=_command)


def _command(args: argparse.Namespace) -> int:
    zones = [z.strip() for z in args.zones.split(",") if z.strip()]
    recording = args.recording if args.recording is not None else default_recording()
    if recording is None:
        raise UsageError("no recording: give --recording (a Kinect file of Jang et al.'s format)")
    if not Path(recording).is_file():
        raise UsageError(f"recording not found: {recording}")
    unknown = [z for z in zones if z not in ZONES]
    if unknown or not zones:
        raise UsageError(
            f"unknown zone {unknown[0] if unknown else ''!r}; known: {', '.join(ZONES)}"
        )
    if args.agents < 1:
        raise UsageError(f"--agents must be at least 1, got {args.agents}")
    if args.v_max is not None and not (np.isfinite(args.v_max) and args.v_max > 0):
        raise UsageError(f"--v-max must be a positive speed in m/s, got {args.v_max}")
    check_output_folder(args.out)
    policy, env_kwargs = load_policy_or_fail(args.policy)
    env_kwargs.update(args.env_kwargs or {})
    try:
        result = run_humanlike(
            policy,
            recording,
            env_kwargs=env_kwargs,
            agents=args.agents,
            zones=zones,
            v_max=args.v_max,
            progress=not args.quiet,
        )
    except ValueError as error:
        raise UsageError(str(error)) from None
    print(result.markdown())
    try:
        paths = write_humanlike(result, args.out)
    except (OSError, ValueError) as error:  # ValueError: an output name is a folder
        raise UsageError(f"cannot write into {args.out}: {error}") from None
    print(f"wrote {len(paths)} files into {args.out}")
    return 0
