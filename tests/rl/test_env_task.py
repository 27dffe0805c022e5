"""The pointing task without the arm: geometry, ISO 9241-9 order, schedules, kernels."""

import math

import numpy as np
import pytest

from rl import Schedule, Zone, iso_sequence, target_positions
from rl import _kernels as K
from rl._task import sample_periods


def test_targets_lie_on_a_30cm_circle_in_a_vertical_plane():
    zone = Zone(height=-0.1, distance=0.4, lateral=0.05)
    targets = target_positions(zone)
    assert targets.shape == (7, 3)
    np.testing.assert_allclose(targets[:, 0], 0.4)  # plane x = distance, facing the person
    radii = np.hypot(targets[:, 1] - 0.05, targets[:, 2] + 0.1)
    np.testing.assert_allclose(radii, 0.15, rtol=0, atol=1e-15)
    # Target 0 on top, then clockwise as the person sees it: to the person's right (-y).
    np.testing.assert_allclose(targets[0], [0.4, 0.05, 0.05], atol=1e-15)
    assert targets[1, 1] < 0.05 and targets[1, 2] > -0.1
    # Neighbours 2π/7 apart: chord 0.30·sin(π/7).
    neighbours = np.linalg.norm(np.diff(targets, axis=0), axis=1)
    np.testing.assert_allclose(neighbours, 0.30 * math.sin(math.pi / 7), rtol=1e-12)


def test_iso_order_goes_across_the_circle_and_visits_every_target():
    assert iso_sequence(0, 8).tolist() == [0, 4, 1, 5, 2, 6, 3, 0]
    assert iso_sequence(5, 4).tolist() == [5, 2, 6, 3]
    targets = target_positions(Zone(0.0, 0.5))
    seq = iso_sequence(3, 15)
    moves = np.linalg.norm(np.diff(targets[seq], axis=0), axis=1)
    # Every movement spans 3 of the 7 arcs: 0.30·sin(3π/7) = 0.2925 m, the longest chord.
    np.testing.assert_allclose(moves, 0.30 * math.sin(3 * math.pi / 7), rtol=1e-12)
    assert sorted(seq[:7].tolist()) == list(range(7))
    # Index of difficulty of the thesis: log2(D/W + 1) = 2 bits.
    from rl._task import AMPLITUDE, TARGET_WIDTH

    assert math.log2(AMPLITUDE / TARGET_WIDTH + 1) == pytest.approx(2.0, rel=1e-15)


def test_protocol_schedules_match_the_thesis():
    g1, g2 = Schedule.protocol("G1"), Schedule.protocol("G2")
    assert g1.pointing == g2.pointing == (60.0,) * 4
    assert g1.rests == (20.0, 5.0, 15.0, 10.0)
    assert g2.rests == (5.0, 10.0, 20.0, 15.0)
    assert g1.switch_time == g2.switch_time == 1.3
    assert g1.periods == [60, 20, 60, 5, 60, 15, 60, 10]
    assert g1.duration == g2.duration == 290.0
    assert Schedule.coerce("G2") == g2
    assert Schedule.coerce({"pointing": [10], "rests": []}).periods == [10.0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pointing": [10, -1], "rests": [5]}, r"pointing\[1\]"),
        ({"pointing": [10], "rests": [5, 5]}, "rests: must have as many"),
        ({"pointing": [], "rests": []}, "at least one"),
        ({"pointing": [10], "rests": [float("nan")]}, r"rests\[0\]"),
        ({"pointing": [10], "rests": [5], "switch_time": 0}, "switch_time"),
        ({"pointing": [10], "rests": [5], "first_target": 7}, "first_target"),
        ({"pointing": "10", "rests": [5]}, "pointing must be a sequence"),
    ],
)
def test_bad_schedules_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Schedule(**kwargs)


def test_zone_coercion_and_validation():
    assert Zone.coerce((0.1, 0.3)) == Zone(0.1, 0.3, 0.0)
    assert Zone.coerce({"height": 0.1, "distance": 0.3}, lateral=0.2).lateral == 0.2
    np.testing.assert_array_equal(Zone(0.1, 0.3, -0.2).centre, [0.3, -0.2, 0.1])
    with pytest.raises(ValueError, match="distance"):
        Zone(0.0, 0.0)
    with pytest.raises(ValueError, match="height"):
        Zone(float("inf"), 0.3)
    with pytest.raises(ValueError, match="zone"):
        Zone.coerce((0.1,))
    with pytest.raises(ValueError, match="unknown keys"):
        Zone.coerce({"height": 0.1, "distance": 0.3, "depth": 1})


def test_training_draws_follow_table_4_1():
    rng = np.random.default_rng(7)
    zones = [Zone.sample(rng) for _ in range(2000)]
    heights = np.array([z.height for z in zones])
    distances = np.array([z.distance for z in zones])
    assert -0.40 <= heights.min() and heights.max() <= 0.20
    assert 0.10 <= distances.min() and distances.max() <= 0.70
    # Uniform: means at the midpoints within 4 standard errors.
    assert abs(heights.mean() + 0.10) < 4 * 0.6 / math.sqrt(12 * 2000)
    assert abs(distances.mean() - 0.40) < 4 * 0.6 / math.sqrt(12 * 2000)
    periods = np.array(sample_periods(rng, 4000))
    pointing, rests = periods[0::2], periods[1::2]
    assert 30.0 <= pointing.min() and pointing.max() <= 90.0
    assert set(np.unique(rests)) == {5.0, 10.0, 15.0, 20.0}


def _locate(step, dt, periods, switch, first, targets):
    """K.locate for environments at the given steps of one schedule; returns their task."""
    n = len(step)
    bounds = np.zeros((n, len(periods) + 1))
    bounds[:, 1:] = np.cumsum(periods)
    task = np.zeros(n, dtype=K.TASK)
    task["steps"] = step
    task["n_periods"] = len(periods)
    task["switch_time"] = switch
    task["order_length"] = 7
    settings = np.zeros((), dtype=K.SETTINGS)
    settings["dt"] = dt
    order = np.broadcast_to(iso_sequence(first, 7), (n, 7)).copy()
    radii = np.broadcast_to(0.01 * np.arange(1.0, 8.0), (n, 7)).copy()
    K.locate(task, settings, bounds, order, targets, radii)
    return task


def test_kernel_switches_targets_every_switch_time_and_rests():
    targets = np.broadcast_to(np.arange(21.0).reshape(1, 7, 3), (96, 7, 3)).copy()
    # Periods: 6.5 s pointing, 2 s rest, 1 s pointing; switch 1.3 s, dt 0.1 s, first target 2.
    task = _locate(np.arange(96), 0.1, [6.5, 2.0, 1.0], 1.3, 2, targets)
    index, resting, target = task["target_index"], task["resting"], task["target"]
    radius, presentation = task["radius"], task["presentation"]
    expected = [2] * 13 + [6] * 13 + [3] * 13 + [0] * 13 + [4] * 13 + [-1] * 20 + [2] * 10
    assert index[:95].tolist() == expected
    assert resting[65:85].all() and not resting[:65].any() and not resting[85:95].any()
    assert index[95] == -1 and resting[95]  # the schedule is over at 9.5 s
    assert task["done"].tolist() == [False] * 95 + [True]
    assert task["period"][95] == 3 and task["period"][:65].max() == 0
    np.testing.assert_array_equal(target[0], [6.0, 7.0, 8.0])  # target 2's position
    np.testing.assert_array_equal(target[70], [0.0, 0.0, 0.0])
    # Each shown target's own radius (target k has radius 0.01 (k + 1) here), 0 while resting.
    np.testing.assert_array_equal(radius[:13], 0.03)
    np.testing.assert_array_equal(radius[13:26], 0.07)
    assert radius[70] == 0.0
    # Every presentation its own number (5 in the first period, 1 in the third), -1 at rest.
    changes = np.flatnonzero(np.diff(presentation[:95])) + 1
    assert changes.tolist() == [13, 26, 39, 52, 65, 85]
    assert presentation[70] == -1 and len(set(presentation[:95].tolist())) == 7


# K.reward's settings in the reward tests (fields of a K.SETTINGS record; tau_F and the effort
# model are arguments of _reward, the controller's and the observation's settings are zero),
# PointingEnv's defaults: dt 0.05 s, tau_P = 0.15 m (not relative to the width), omega_P = 100
# and omega_F = 0.01 (so rho = rho_P + 1e-4 rho_F), and none of the controller's costs, the
# slow-hit rule or the selection bonus; the targets have 5 cm radius.
REWARD_SETTINGS = {
    "dt": 0.05,
    "tau_p": 0.15,
    "tau_p_per_width": 0.0,
    "hit_bonus": 0.0,
    "omega_p": 100.0,
    "omega_f": 0.01,
    "control_cost": 0.0,
    "change_cost": 0.0,
    "hit_speed": math.inf,
    "selection_bonus": 0.0,
}
# What _reward returns after the effort: fields of the step's record (K.STEP).
REWARD_OUTPUTS = (
    "reward",
    "reward_pointing",
    "reward_fatigue",
    "cost_control",
    "cost_change",
    "distance",
    "hit",
)


def _reward(
    fingertip, torque, load, active, tmax, target, resting, mode, tau_f, radius=0.05, **given
):
    """K.effort, then K.reward with `given` (settings or the arrays below) in place of
    REWARD_SETTINGS and of the defaults below; returns the effort and the outputs. A given
    `selected` array receives the selection flags the kernel sets."""
    n = len(fingertip)
    settings = {**REWARD_SETTINGS, "tau_f": tau_f, "effort_mode": mode}
    arrays = {
        "fingertip_before": fingertip,  # no motion over the step
        "applied": np.zeros((n, 4)),
        "previous": np.zeros((n, 4)),
        "selected": np.zeros(n, dtype=bool),
    }
    unknown = set(given) - set(settings) - set(arrays)
    assert not unknown, f"K.reward has no setting or argument {unknown}"
    assert set(settings) <= set(K.SETTINGS.names)
    settings.update((k, v) for k, v in given.items() if k in settings)
    arrays.update((k, v) for k, v in given.items() if k in arrays)
    record = np.zeros((), dtype=K.SETTINGS)
    for name, value in settings.items():
        record[name] = value
    controller = np.zeros(n, dtype=K.CONTROLLER)
    controller["mvt"][:, 0] = tmax  # T_max, the shoulder's MVT
    controller["applied"], controller["previous"] = arrays["applied"], arrays["previous"]
    task = np.zeros(n, dtype=K.TASK)
    task["target"], task["radius"], task["resting"] = target, radius, resting
    task["selected"] = arrays["selected"]
    out = np.zeros(n, dtype=K.STEP)
    out["fingertip_before"] = arrays["fingertip_before"]
    K.effort(torque, load, active, controller, record, out)
    K.reward(fingertip, controller, task, record, out)
    arrays["selected"][:] = task["selected"]
    # The shown target is recorded in the step's outputs.
    np.testing.assert_array_equal(out["target"], task["target"])
    assert out["radius"].tolist() == task["radius"].tolist()
    assert out["resting"].tolist() == task["resting"].tolist()
    return out["effort"].copy(), *(out[name].copy() for name in REWARD_OUTPUTS)


def test_tau_p_per_width_scales_the_nearness_term_with_the_target():
    fingertip = np.array([[0.1, 0.0, 0.0], [0.03, 0.0, 0.0]])
    target, resting = np.zeros((2, 3)), np.zeros(2, dtype=bool)
    zeros = np.zeros((2, 3)), np.zeros((2, 6)), np.zeros((2, 6)), np.full(2, 50.0)
    torque, load, active, tmax = zeros
    # The targets are 10 cm wide (radius 0.05): k = 3 gives tau_P = 0.3 m, k = 1.5 the
    # thesis's 0.15 m; 0 keeps the fixed 0.15 m.
    for k, tau in ((3.0, 0.3), (1.5, 0.15), (0.0, 0.15)):
        _, _, rho_p, *_ = _reward(
            fingertip, torque, load, active, tmax, target, resting, K.EFFORT_3CCR, 0.1,
            tau_p_per_width=k,
        )  # fmt: skip
        np.testing.assert_allclose(rho_p, [math.exp(-((0.1 / tau) ** 2)), 1.0], rtol=1e-15)


def test_hit_bonus_pays_only_inside_the_target():
    # A fingertip 3 cm from the centre of a 2 cm target (outside) and one 5 mm from it (inside).
    fingertip = np.array([[0.03, 0.0, 0.0], [0.0, 0.005, 0.0]])
    target, resting = np.zeros((2, 3)), np.zeros(2, dtype=bool)
    torque, load, active, tmax = np.zeros((2, 3)), np.zeros((2, 6)), np.zeros((2, 6)), np.ones(2)
    for bonus in (0.0, 0.5, 2.0):
        _, reward, rho_p, *_ = _reward(
            fingertip, torque, load, active, tmax, target, resting, K.EFFORT_3CCR, 0.1,
            radius=0.01, hit_bonus=bonus,
        )  # fmt: skip
        np.testing.assert_allclose(rho_p, [math.exp(-((0.03 / 0.15) ** 2)), 1.0 + bonus])
        # rho = 0.01 (100 rho_P + 0.01 rho_F), rho_F = 1 at zero effort
        np.testing.assert_allclose(reward, rho_p + 1e-4, rtol=1e-14)


def test_reward_kernel_matches_the_thesis_formulas():
    n = 4
    fingertip = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.04, 0.0], [0.3, 0.0, 0.0]])
    target = np.zeros((n, 3))
    resting = np.array([False, False, False, True])
    torque = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 5.0], [0.0, 0.0, 0.0]])
    load = np.zeros((n, 6))
    load[:, 0] = 30.0
    active = np.zeros((n, 6))
    active[:, 0] = 20.0
    active[:, 3] = 10.0
    tmax = np.full(n, 50.0)
    for mode, expected_effort in (
        (K.EFFORT_3CCR, math.sqrt(0.1**2 + 0.1**2)),
        (K.EFFORT_INSTANTANEOUS, None),
    ):
        eff, reward, rho_p, rho_f, control, change, distance, hit = _reward(
            fingertip, torque, load, active, tmax, target, resting, mode, 0.1
        )
        if expected_effort is None:
            np.testing.assert_allclose(eff, [0.1, 0.0, 0.1, 0.0], rtol=1e-15)
        else:
            np.testing.assert_allclose(eff, expected_effort, rtol=1e-15)
        np.testing.assert_allclose(rho_f, np.exp(-((eff / 0.1) ** 2)), rtol=1e-15)
        # Hit (d = 0 and d = 0.04 < 0.05), a miss at 0.1 m, and rest (no pointing term).
        np.testing.assert_allclose(rho_p, [1.0, math.exp(-4.0 / 9.0), 1.0, 0.0], rtol=1e-15)
        assert hit.tolist() == [True, False, True, False]
        np.testing.assert_allclose(distance[:3], [0.0, 0.1, 0.04], rtol=1e-15)
        assert math.isnan(distance[3])
        np.testing.assert_allclose(reward, rho_p + 1e-4 * rho_f, rtol=1e-15)
        assert not control.any() and not change.any()
    # tau_f = 0: the limit tau_f -> 0+.
    out = _reward(fingertip, torque, load, load.copy(), tmax, target, resting, K.EFFORT_3CCR, 0.0)
    np.testing.assert_array_equal(out[3], 1.0)
    out = _reward(fingertip, torque, load, active, tmax, target, resting, K.EFFORT_3CCR, 0.0)
    np.testing.assert_array_equal(out[3], 0.0)


def test_reward_kernel_costs_and_slow_hits():
    n = 2
    fingertip = np.zeros((n, 3))
    target = np.zeros((n, 3))
    resting = np.zeros(n, dtype=bool)
    applied = np.array([[0.5, -0.5, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    previous = np.array([[0.0, -0.5, 0.5, 1.0], [0.0, 0.0, 0.0, 0.0]])
    # The fingertip moved 1 cm (0.2 m/s over 0.05 s) in arm 0 and 4 mm (0.08 m/s) in arm 1.
    before = np.array([[0.01, 0.0, 0.0], [0.0, 0.004, 0.0]])
    torque, load, active = np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 6))
    _, reward, rho_p, _, control, change, _, hit = _reward(
        fingertip, torque, load, active, np.full(n, 50.0), target, resting, K.EFFORT_3CCR,
        0.1, applied=applied, previous=previous, fingertip_before=before,
        control_cost=30.0, change_cost=300.0, hit_speed=0.1,
    )  # fmt: skip
    # Mean over the four joints: (0.25 + 0.25 + 0 + 1) / 4 and (0.25 + 0 + 0.25 + 0) / 4.
    np.testing.assert_allclose(control, [30.0 * 1.5 / 4, 0.0], rtol=1e-15)
    np.testing.assert_allclose(change, [300.0 * 0.5 / 4, 0.0], rtol=1e-15)
    # Inside the target, but arm 0 is too fast (0.2 > 0.1 m/s) to count as a hit.
    assert hit.tolist() == [False, True]
    np.testing.assert_allclose(rho_p, [1.0 * math.exp(0.0), 1.0])  # d = 0: exp(0) = 1 anyway
    np.testing.assert_allclose(reward, 1.0 + 1e-4 - control - change, rtol=1e-15)


def test_selection_pays_once_per_presentation_and_shaping_telescopes():
    # One arm on a target: the first hit pays the bonus and sets `selected`, later hits nothing.
    n = 1
    tip, target = np.zeros((n, 3)), np.zeros((n, 3))
    zeros3, zeros6 = np.zeros((n, 3)), np.zeros((n, 6))
    selected = np.zeros(n, dtype=bool)
    paid = []
    for _ in range(3):
        out = _reward(
            tip, zeros3, zeros6, zeros6, np.full(n, 50.0), target, np.zeros(n, dtype=bool),
            K.EFFORT_3CCR, 0.1, selection_bonus=20.0, selected=selected,
        )  # fmt: skip
        paid.append(out[2][0])
    assert paid == [20.0, 0.0, 0.0] and selected[0]
    # Shaping: a new presentation clears the selection; F = γΦ' - Φ sums (discounted) to
    # -Φ(s0) + γ^T Φ(s_T) whatever the path (Ng et al. 1999).
    rng = np.random.default_rng(0)
    gamma, tau_p = 0.99, 0.15
    task = np.zeros(n, dtype=K.TASK)  # the target at the origin, shown, selected
    task["potential"] = np.exp(-0.09 / tau_p**2)  # the start 0.3 m from the target
    start = task["potential"][0]
    task["selected"] = True
    settings = np.zeros((), dtype=K.SETTINGS)
    settings["tau_p"], settings["shaping_gamma"] = tau_p, gamma
    settings["omega_p"], settings["selection_bonus"] = 100.0, 1.0  # scale 0.01 · 100 · 1 = 1
    total, discount = 0.0, 1.0
    for step in range(50):
        tip = rng.uniform(-0.3, 0.3, (n, 3))
        out = np.zeros(n, dtype=K.STEP)  # the step's reward and shaping
        task["presentation"] = 1 if step < 25 else 2  # two presentations
        K.shape(tip, task, settings, out)
        assert not task["selected"][0] and task["shown"][0] == task["presentation"][0]
        assert out["reward"][0] == out["reward_shaping"][0]
        total += discount * out["reward_shaping"][0]
        discount *= gamma
    final = np.exp(-np.sum(tip**2) / tau_p**2)
    assert total == pytest.approx(-start + discount * final, rel=1e-12)
