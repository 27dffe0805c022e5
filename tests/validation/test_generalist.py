"""The generalist's yardstick: held-out layouts inside reach and region, the goals' table."""

import numpy as np
import pytest

from arm.population import named, parse_population
from rl.layout import REACH_MARGIN, TrainingRegion, check_layout
from validation import cli
from validation.generalist import WIDTHS, random_layouts

GENERALIST = {
    "amplitude": [0.1, 0.45],
    "target_width": [0.02, 0.2],
    "lateral_offset": [-0.2, 0.2],
    "zone_height": [-0.45, 0.3],
    "bodies": "male:0.5,stature=1.45-2.00,mass=40-120",
}


def test_held_out_layouts_lie_in_reach_and_region_of_everyone_and_reproduce():
    people = parse_population("male:0.5,stature=p5-p95,mass=p5-p95,n=6,seed=3")
    region = TrainingRegion.from_env_kwargs(GENERALIST)
    layouts = random_layouts(5, people, region, seed=7)
    again = random_layouts(5, people, region, seed=7)
    other = random_layouts(5, people, region, seed=8)
    assert [x.positions.tolist() for x in layouts] == [x.positions.tolist() for x in again]
    assert layouts[0].positions.tolist() != other[0].positions.tolist()
    for layout in layouts:
        assert 3 <= layout.n_targets <= 8
        assert check_layout(layout, people, region) == []
        assert np.all((WIDTHS[0] <= layout.widths) & (layout.widths <= WIDTHS[1]))
        # Never the same target twice in a row.
        assert np.all(np.diff(np.array(layout.order)) != 0)
        for person in people:
            near = np.linalg.norm(layout.shoulder_positions(person.stature), axis=1)
            assert np.all(near - 0.5 * layout.widths <= person.reach - REACH_MARGIN + 1e-9)


def test_held_out_layouts_refuse_people_outside_the_training_bodies():
    region = TrainingRegion.from_env_kwargs({})  # the thesis's 80 kg man and 65 kg woman
    with pytest.raises(ValueError, match="jang-participant"):
        random_layouts(1, [named("jang-participant")], region)
    with pytest.raises(ValueError, match="n must be"):
        random_layouts(0, [named("average-man")], TrainingRegion.from_env_kwargs(GENERALIST))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--layouts", "0"], "--layouts"),
        (["--recording", "/nonexistent/recording.txt"], "recording not found"),
    ],
)
def test_the_command_refuses_bad_input_with_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    code = cli.main(["generalist", "--specialist", "x", "--out", str(out), *argv])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not out.exists()


def test_an_agent_beside_itself_passes_the_comparisons_and_the_files_are_written(tmp_path):
    from rl import load_policy
    from validation.evaluate import policy_env_kwargs
    from validation.generalist import run_generalist, write_generalist
    from validation.protocol import SHIPPED_POLICY
    from validation.recorded import default_recording

    policy, kwargs = load_policy(SHIPPED_POLICY), policy_env_kwargs(SHIPPED_POLICY)
    agent = ("shipped", policy, kwargs)
    result = run_generalist(
        agent,
        agent,
        default_recording(),
        n_layouts=1,
        population="average-man",
        per_zone=1,
        progress=False,
    )
    rows = {row["measure"]: row for row in result.table()}
    for measure in ("protocol: hit rate", "protocol: time to reach (s)"):
        assert rows[measure]["generalist"] == rows[measure]["specialist"]
        assert rows[measure]["pass"] == "pass"
    # The participant's largest torque is checked against his MVT (57.2 N·m, the data's README).
    torque = rows["participant's body, matching task: largest shoulder torque (N·m)"]
    assert torque["goal"] == "<= MVT 57.2"
    # Every held-out presentation falls in one width bin and one reach bin.
    counts = dict.fromkeys(("wide", "reach", "shoulder's height", "sideways"), 0)
    groups = {"wide": 3, "reach": 3, "shoulder's height": 3, "sideways": 3}
    for measure, row in rows.items():
        if measure.startswith("held-out: ") and "presentations" in measure:
            count = int(measure.rsplit("(", 1)[1].split()[0])
            # Rows follow one another group by group: width, reach, height, side.
            key = next(k for k in counts if groups[k] > 0)
            groups[key] -= 1
            counts[key] += count
            np.testing.assert_equal(row["generalist"], row["specialist"])  # NaN if empty
    assert set(counts.values()) == {result.generalist.held_out_hit.size}
    assert result.generalist.held_out_hit.size > 0
    paths = write_generalist(result, tmp_path)
    assert sorted(p.name for p in paths) == ["generalist.csv", "generalist.md", "generalist.png"]
    assert (tmp_path / "generalist.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
