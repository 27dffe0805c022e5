"""Layouts: the file format, its errors, the eye frame, the orders and the checks."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import validation
from arm.population import from_stature, named
from rl import Zone, iso_sequence, target_positions
from rl.layout import (
    REACH_MARGIN,
    TrainingRegion,
    check_layout,
    eye_from_shoulder,
    layout_from_dict,
    outside_reach,
    random_order,
    read_layout,
)

LAYOUTS = Path(validation.__file__).parent / "layouts"
#: Only the reach counts: any depth, any body.
REACH_ONLY = TrainingRegion(distance=(0.0, 2.0), body_mass={}, shoulder_mvt={}, lengths={})


def base(**changes) -> dict:
    data = {
        "name": "two",
        "targets": [
            {"label": "a", "position": [0.3, 0.0, 0.0], "width": 0.1},
            {"label": "b", "position": [0.3, -0.1, 0.05], "width": 0.1},
        ],
        "order": [0, 1],
        "switch_time": 1.3,
        "pointing": [60, 60],
        "rests": [20],
    }
    data.update(changes)
    return data


def test_a_target_list_reads_as_given():
    layout = layout_from_dict(base())
    assert layout.labels == ("a", "b")
    np.testing.assert_array_equal(layout.positions, [[0.3, 0.0, 0.0], [0.3, -0.1, 0.05]])
    assert layout.schedule.periods == [60.0, 20.0, 60.0]
    assert layout.schedule.switch_time == 1.3
    assert layout.order == (0, 1)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"targets": [{"position": [0.3, 0, 0], "width": 0.9}]},
            r"targets\[0\]\.width: must be 0.01 to 0.5 m, got 0.9",
        ),
        (
            {"targets": [{"position": [0.3, 0], "width": 0.1}]},
            r"targets\[0\]\.position: must be \[x, y, z\]",
        ),
        (
            {"targets": [{"position": [0.3, 0, 5.0], "width": 0.1}]},
            r"targets\[0\]\.position\.z: must be -2 to 2 m",
        ),
        ({"targets": [{"position": [0.3, 0, 0]}]}, r"targets\[0\]\.width: missing"),
        ({"order": [0, 2]}, r"order\.sequence\[1\]: must be a target index 0 to 1, got 2"),
        ({"order": "iso"}, r"'iso' .* needs an odd number of targets"),
        ({"order": {"kind": "random", "seed": 1}}, r"order\.length: must be an integer"),
        ({"order": {"kind": "spiral"}}, r"order\.kind: must be one of"),
        ({"switch_time": 0.0}, r"switch_time: must be 0.1 to 60 s, got 0.0"),
        ({"switch_time": "1.3"}, r"switch_time: must be a number"),
        ({"pointing": [60, -1]}, r"pointing\[1\]: must be 0.5 to 3600 s"),
        ({"rests": [20, 5, 5]}, r"rests: must have as many entries as pointing \(2\) or one fewer"),
        ({"frame": "head"}, r"frame: must be one of shoulder, eye"),
        ({"colour": "red"}, r"unknown key\(s\) \['colour'\]"),
    ],
)
def test_a_bad_field_is_named_with_its_range(change, message):
    with pytest.raises(ValueError, match=message):
        layout_from_dict(base(**change))


def test_missing_fields_are_named():
    data = base()
    del data["switch_time"]
    with pytest.raises(ValueError, match="switch_time: missing"):
        layout_from_dict(data)
    with pytest.raises(ValueError, match="either 'targets'"):
        layout_from_dict(base(circle={"centre": [0.3, 0, 0]}))


def test_a_file_that_is_not_json_is_refused(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text("{'targets': __import__('os')}")
    with pytest.raises(ValueError, match=r"broken\.json: not JSON"):
        read_layout(path)
    with pytest.raises(ValueError, match="layout file not found"):
        read_layout(tmp_path / "missing.json")


def test_toml_reads_like_json(tmp_path):
    pytest.importorskip("tomllib")
    path = tmp_path / "menu.toml"
    path.write_text(
        'name = "menu"\nswitch_time = 1.5\npointing = [30.0]\nrests = []\norder = [1, 0]\n'
        "width = 0.1\n[[targets]]\nposition = [0.3, 0.0, 0.0]\n"
        "[[targets]]\nposition = [0.3, -0.1, 0.0]\n"
    )
    layout = read_layout(path)
    assert layout.order == (1, 0) and layout.n_targets == 2


def test_the_circle_is_rls_own():
    layout = layout_from_dict(
        {
            "circle": {"centre": [0.3, 0.0, -0.35], "amplitude": 0.3, "count": 7, "width": 0.1},
            "switch_time": 1.3,
            "pointing": [60],
            "rests": [],
        }
    )
    expected = target_positions(Zone(height=-0.35, distance=0.3))
    np.testing.assert_array_equal(layout.positions, expected)
    # 'iso' is the default order: each target followed by the one 4 places on (7 targets).
    assert layout.order == (0, 4, 1, 5, 2, 6, 3)
    assert layout.order == tuple(iso_sequence(0, 7))


def test_eye_frame_moves_with_stature():
    layout = layout_from_dict(base(frame="eye"))
    with pytest.raises(ValueError, match="give the stature"):
        layout.shoulder_positions()
    # Drillis & Contini: the eye 0.936 H - 0.818 H = 0.118 H above the shoulder, half of
    # 0.259 H to its left; for H = 1.50 and 2.00 m by hand.
    short = layout.shoulder_positions(1.50)
    tall = layout.shoulder_positions(2.00)
    np.testing.assert_allclose(short[0], [0.3, 0.19425, 0.177])
    np.testing.assert_allclose(tall[0], [0.3, 0.259, 0.236])
    np.testing.assert_allclose(
        tall - short, np.tile(eye_from_shoulder(2.0) - eye_from_shoulder(1.5), (2, 1))
    )


@settings(max_examples=50, deadline=None)
@given(st.integers(2, 12), st.integers(1, 300), st.integers(0, 2**31))
def test_random_order_never_repeats_and_reproduces(n, length, seed):
    order = random_order(n, length, seed)
    assert len(order) == length and all(0 <= i < n for i in order)
    assert all(a != b for a, b in itertools.pairwise(order))
    assert order == random_order(n, length, seed)


def test_random_order_visits_targets_evenly():
    counts = np.bincount(random_order(5, 50_000, seed=3), minlength=5)
    # Uniform over the other targets gives a uniform stationary distribution: 10000 each.
    assert np.all(np.abs(counts - 10_000) < 400)


@pytest.mark.parametrize("path", sorted(LAYOUTS.glob("*.json")), ids=lambda p: p.stem)
def test_shipped_layouts_read(path):
    layout = read_layout(path)
    assert layout.name == path.stem
    assert layout.description


def test_thesis_layouts_are_its_zones_and_schedule():
    from validation.protocol import ZONES

    for zone, schedule in [("shoulder-bent", "G1"), ("waist-straight", "G1")]:
        layout = read_layout(LAYOUTS / f"thesis-{zone}.json")
        np.testing.assert_array_equal(layout.positions, target_positions(ZONES[zone]))
        assert layout.schedule == type(layout.schedule).protocol(schedule)
        np.testing.assert_array_equal(layout.widths, 0.10)


# ---------------------------------------------------------------------------------- checks
def far_layout(distance: float) -> dict:
    return base(
        targets=[{"label": "far", "position": [distance, 0.0, 0.0], "width": 0.1}], order=[0]
    )


@pytest.mark.parametrize("stature", [1.50, 1.95])
def test_out_of_reach_is_refused_for_short_and_tall(stature):
    person = from_stature("female" if stature < 1.7 else "male", stature, 60.0, 40.0)
    reach = person.reach  # de Leva: (281.7 + 268.9 + 187.9) mm / 1741 mm = 0.42418 H
    assert math.isclose(reach, 0.42418 * stature, rel_tol=1e-4)
    # The near edge just inside reach - margin passes; just outside is refused.
    inside = layout_from_dict(far_layout(reach - REACH_MARGIN + 0.05 - 0.005))
    outside = layout_from_dict(far_layout(reach - REACH_MARGIN + 0.05 + 0.005))
    region = REACH_ONLY
    assert check_layout(inside, [person], region) == []
    problems = check_layout(outside, [person], region)
    assert [p.kind for p in problems] == ["reach"]
    assert "target far" in problems[0].message and person.label in problems[0].message


def test_a_tall_person_reaches_what_a_short_one_cannot():
    layout = layout_from_dict(far_layout(0.66))  # near edge 0.61 m: 0.586 (short), 0.756 (tall)
    short, tall = from_stature("female", 1.50, 55.0, 29.2), from_stature("male", 1.90, 85.0, 54.9)
    kinds = {p.person: p.kind for p in check_layout(layout, [short, tall], REACH_ONLY)}
    assert kinds == {short.label: "reach"}


def test_training_region_edges():
    region = TrainingRegion()
    # The thesis's circles: centre 0.10-0.70 m in front, -0.40 to +0.20 m high, radius 0.15.
    assert region.contains([0.30, 0.0, 0.35], 0.10) == []  # the top of the highest circle
    assert region.contains([0.30, 0.0, 0.36], 0.10)
    assert region.contains([0.30, 0.15, 0.20], 0.10) == []  # the side of the highest circle
    assert region.contains([0.30, 0.15, 0.25], 0.10)  # above it: on no circle
    assert region.contains([0.30, 0.16, 0.0], 0.10)
    assert region.contains([0.75, 0.0, 0.0], 0.10)
    assert "width 0.05" in region.contains([0.30, 0.0, 0.0], 0.05)[0]


def test_switch_time_outside_training_is_reported():
    layout = layout_from_dict(base(switch_time=0.5))
    problems = check_layout(layout, [named("average-man")])
    assert [p.kind for p in problems] == ["training"] and "switch time 0.5" in problems[0].message


def test_region_from_a_generalist_policy_settings():
    region = TrainingRegion.from_env_kwargs({"amplitude": [0.1, 0.4], "target_width": [0.02, 0.2]})
    assert region.radius == 0.2 and region.width == (0.02, 0.2)
    assert region.contains([0.3, 0.0, 0.0], 0.05) == []


def test_layout_file_is_data_only(tmp_path):
    # A file holding what would be code elsewhere is only ever a string here.
    data = base(name="__import__('os').system('false')")
    path = tmp_path / "x.json"
    path.write_text(json.dumps(data))
    assert read_layout(path).name == data["name"]


def test_bodies_outside_the_training_are_named():
    from arm.population import parse_population

    layout = read_layout(LAYOUTS / "thesis-shoulder-bent.json")
    inside = parse_population("thesis:24+average-man+average-woman")
    assert check_layout(layout, inside) == []
    problems = check_layout(layout, [named("jang-participant")])
    assert [p.kind for p in problems] == ["body"]
    # The participant (REFERENCES: 71.1 kg, upper arm 0.275 m) against the thesis's N(80, 1) kg.
    assert "body mass 71.1 kg (trained 77 to 83)" in problems[0].message
    assert "upper arm length 0.275 m" in problems[0].message


target = st.fixed_dictionaries(
    {
        "position": st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
        "width": st.floats(0.01, 0.5),
    }
)


@settings(max_examples=60, deadline=None)
@given(st.lists(target, min_size=1, max_size=10), st.floats(1.4, 1.8), st.floats(0.0, 0.3))
def test_a_taller_person_never_has_more_targets_out_of_reach(targets, stature, taller):
    layout = layout_from_dict(base(targets=targets, order=[0]))
    np.testing.assert_array_equal(layout.positions, [t["position"] for t in targets])
    short = from_stature("male", stature, 70.0, 50.0, label="short")
    tall = from_stature("male", stature + taller, 70.0, 50.0, label="tall")
    problems = check_layout(layout, [short, tall], REACH_ONLY)
    out = {who: {p.target for p in problems if p.person == who} for who in ("short", "tall")}
    assert out["tall"] <= out["short"]


def test_a_target_nearer_than_the_folded_arm_reaches_is_refused():
    # The average man: upper arm 0.2906 m, forearm and hand 0.5044 m; with the elbow at its
    # 150° stop the fingertip is sqrt(0.2906² + 0.5044² - 2·0.2906·0.5044·cos 30°) = 0.2915 m
    # from the shoulder, so a target's far edge must lie beyond 0.3415 m (0.05 m margin).
    man = named("average-man")

    def at(distance):
        return layout_from_dict(
            {
                "targets": [{"position": [distance, 0.0, 0.0]}, {"position": [0.45, 0.0, -0.1]}],
                "width": 0.02,
                "switch_time": 1.5,
                "pointing": [30],
                "rests": [],
            }
        )

    near = [p for p in check_layout(at(0.3415 - 0.01 - 0.002), [man]) if p.kind == "reach"]
    assert len(near) == 1 and "elbow flexed" in near[0].message and near[0].target == "T0"
    assert [p for p in check_layout(at(0.3415 - 0.01 + 0.002), [man]) if p.kind == "reach"] == []


def test_outside_reach_at_its_edges():
    # A thesis man: fingertip 0.2915 m with the elbow at its stop, 0.795 m straight; 0.05 m margin.
    fingertip = (0.2915, 0.795)
    width = 0.1
    # Near edges 0.745 - 1e-6 and 0.745 + 1e-6 against 0.795 - 0.05; far edges against 0.3415.
    too_near, too_far = outside_reach(
        [0.795 - 1e-6, 0.795 + 1e-6, 0.2915 + 1e-6, 0.2915 - 1e-6], width, fingertip
    )
    assert too_far.tolist() == [False, True, False, False]
    assert too_near.tolist() == [False, False, False, True]
