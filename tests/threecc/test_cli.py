"""The `threecc` command-line tool, run through its installed entry point in a subprocess."""

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from threecc import Params, simulate

THESIS = Params.preset("cheema2020")


@pytest.fixture(scope="module")
def exe() -> str:
    script = Path(sys.executable).parent / "threecc"
    found = str(script) if script.exists() else shutil.which("threecc")
    if found is None:
        pytest.fail("the `threecc` entry point is not installed (pip install -e .)")
    return found


def run(exe, *args, cwd):
    return subprocess.run(
        [exe, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=120
    )


def one_line_error(result, status=2):
    assert result.returncode == status, (result.returncode, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    return lines[0]


def borg_rows(params=THESIS, slope=0.3, level=30.0, noise=0.0, seed=0):
    """Rows of a rating CSV: 60 s holds at `level` with rests, ratings between load samples."""
    rng = np.random.default_rng(seed)
    changes = [(0.0, level), (60.0, 0.0), (80.0, level), (140.0, 0.0), (150.0, level), (210.0, 0.0)]
    ratings = [20.0, 45.0, 60.0, 75.0, 100.0, 130.0, 140.0, 145.0, 170.0, 200.0, 210.0]
    t_load = np.array([c[0] for c in changes])
    load = np.array([c[1] for c in changes])
    times = np.union1d(t_load, ratings)
    held = load[np.searchsorted(t_load, times, side="right") - 1]
    MF = simulate(times, held, params).MF
    rows = []
    for t, value in zip(times, MF, strict=True):
        rating = f"{slope * value + rng.normal(0.0, noise):.6f}" if t in ratings else ""
        given = dict(changes).get(t)
        rows.append((t, "" if given is None else given, rating))
    return rows


def write_csv(path, header, rows):
    lines = [",".join(header)] + [",".join(str(c) for c in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture
def ratings(tmp_path):
    return write_csv(tmp_path / "ratings.csv", ["time", "load", "borg"], borg_rows(noise=0.02))


# --- good input -------------------------------------------------------------------------------


def test_fit_prints_a_table_and_writes_json_and_plot(exe, ratings, tmp_path):
    result = run(exe, "fit", ratings, "--out", "fit.json", "--plot", "fit.png", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    # Nothing on stderr but, on a loaded machine where the fit takes over PROGRESS_AFTER, the
    # progress lines.
    noise = [x for x in result.stderr.splitlines() if not x.startswith("threecc fit: model ")]
    assert noise == []
    table = result.stdout
    assert "parameter" in table and "95 % CI" in table and "RMSE" in table
    document = json.loads((tmp_path / "fit.json").read_text())
    assert set(document["params"]) == {"F", "R", "r", "LD", "LR", "slope"}
    assert set(document["stderr"]) == {"F", "R"}
    assert document["success"] is True and isinstance(document["message"], str)
    assert 0.0 < document["rmse"] < 0.05  # the ratings carry 0.02 of noise
    assert document["params"]["F"] == pytest.approx(THESIS.F, rel=0.02)
    assert document["params"]["R"] == pytest.approx(THESIS.R, rel=0.1)
    assert document["params"]["r"] == 7.5 and document["params"]["slope"] == 0.3
    assert (tmp_path / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Nothing else appeared: no temporary files left next to the outputs.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit.json", "fit.png", "ratings.csv"]


def test_torque_column_recordings_and_both_backends(exe, tmp_path):
    mvt = 50.0
    rows = []
    for name, level in (("low", 25.0), ("high", 40.0)):
        for t, load, rating in borg_rows(level=level):
            torque = "" if load == "" else load * mvt / 100.0
            rows.append((name, t, torque, rating))
    data = write_csv(tmp_path / "torque.csv", ["recording", "time", "torque", "borg"], rows)
    values = {}
    for backend in ("scipy", "casadi"):
        result = run(
            exe, "fit", data, "--mvt", mvt, "--free", "F,R,r", "--backend", backend,
            "--set", "r=3", "--out", f"{backend}.json", cwd=tmp_path,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        values[backend] = json.loads((tmp_path / f"{backend}.json").read_text())["params"]
    for name in ("F", "R", "r"):
        # Noise-free ratings from the thesis's parameters: both recover them.
        assert values["scipy"][name] == pytest.approx(getattr(THESIS, name), rel=1e-5)
        assert values["casadi"][name] == pytest.approx(values["scipy"][name], rel=1e-4)


def test_simulate_writes_the_hand_derived_trajectory(exe, tmp_path):
    # Constant 30 %MVC from rest stays in DRIVE: M_A = L_D TL/(L_D + F) (1 - exp(-(L_D + F) t)).
    loads = write_csv(tmp_path / "loads.csv", ["time", "load"], [(0, 30), (0.5, 30), (1, 30)])
    result = run(exe, "simulate", loads, "--out", "out.csv", "--plot", "out.svg", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = (tmp_path / "out.csv").read_text().splitlines()
    assert lines[0] == "time,load,MA,MF,MR,borg"
    table = np.array([[float(c) for c in line.split(",")] for line in lines[1:]])
    k = THESIS.LD + THESIS.F
    expected = THESIS.LD * 30.0 / k * (1.0 - np.exp(-k * table[:, 0]))
    np.testing.assert_allclose(table[:, 2], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(table[:, 2:5].sum(axis=1), 100.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(table[:, 5], 0.3 * table[:, 3], rtol=1e-15)
    assert (tmp_path / "out.svg").read_text().lstrip().startswith("<?xml")
    # Without --out the CSV goes to stdout.
    result = run(exe, "simulate", loads, "--preset", "jang2017", cwd=tmp_path)
    assert result.returncode == 0 and result.stdout.splitlines()[0] == "time,load,MA,MF,MR,borg"


def test_endurance_and_presets(exe, tmp_path):
    result = run(exe, "endurance", "--preset", "cheema2020", "--load", "20,50,80,5", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    rows = {line.split()[0]: line.split()[1] for line in result.stdout.splitlines()[2:]}
    # REFERENCES.md §2: 3CC with the thesis's parameters, 419.6 / 74.2 / 17.5 s, from
    # ET = -ln(1 - R (100 - TL) / (F TL)) / R, printed to six digits.
    for load, anchor in ((20, 419.6), (50, 74.2), (80, 17.5)):
        closed = -math.log(1.0 - THESIS.R * (100 - load) / (THESIS.F * load)) / THESIS.R
        assert float(rows[str(load)]) == pytest.approx(closed, rel=1e-5)
        assert float(rows[str(load)]) == pytest.approx(anchor, abs=0.05)
    assert rows["5"] == "inf"
    result = run(exe, "presets", cwd=tmp_path)
    assert result.returncode == 0
    line = next(line for line in result.stdout.splitlines() if line.startswith("cheema2020"))
    assert line.split()[1:5] == ["0.0146", "0.0022", "7.5", "10"]


def test_help_documents_the_csv_format(exe, tmp_path):
    result = run(exe, "fit", "--help", cwd=tmp_path)
    assert result.returncode == 0
    for column in ("time", "load", "torque", "borg", "MF", "recording", "Blank cells"):
        assert column in result.stdout


def test_progress_and_identifiability_warnings_go_to_stderr(exe, tmp_path):
    # A load that only rises: r never applies, so fitting it must be flagged.
    rows = [(t, 10 + t / 10, f"{0.3 * mf:.6f}") for t, mf in zip(
        np.arange(0.0, 121.0, 10.0),
        simulate(np.arange(0.0, 121.0, 10.0), 10 + np.arange(0.0, 121.0, 10.0) / 10, THESIS).MF,
        strict=True,
    )]  # fmt: skip
    data = write_csv(tmp_path / "rising.csv", ["time", "load", "borg"], rows)
    result = run(exe, "fit", data, "--free", "F,r", "--progress", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stderr.strip().splitlines()
    assert any(line.startswith("threecc fit: model evaluation 1,") for line in lines)
    assert lines[-1].startswith("threecc fit: warning: the data cannot determine r")
    assert "not identifiable" in result.stdout


# --- bad input --------------------------------------------------------------------------------

GOOD = "time,load,borg\n0,30,\n30,,1.5\n60,0,2.9\n90,30,2.0\n150,0,3.9\n"


@pytest.mark.parametrize(
    ("content", "args", "message"),
    [
        (None, [], r"cannot read 'data.csv': No such file"),
        ("time,lod,borg\n0,30,\n60,0,3\n", [], r"unknown column 'lod' \(did you mean 'load'\?\)"),
        ("time,load,Brog\n0,30,\n60,0,3\n", [], r"did you mean 'borg'"),
        ("time,borg\n0,1\n60,3\n", [], r"missing column 'load'"),
        ("time,load,borg\n0,30,\n60,x1,3\n", [], r"line 3, column 'load': 'x1' is not a number"),
        ("time,load,borg\n0,30,\n60,0,3\n60,0,3\n", [], r"line 4: time 60 does not increase"),
        ("time,load,borg\n0,130,\n60,0,3\n", [], r"line 2: load 130 is outside \[0, 100\]"),
        ("time,load,borg\n0,30,\n60,0,-1\n", [], r"borg rating -1 is negative"),
        ("time,load\n0,30\n60,0\n", [], r"no observations"),
        ("time,load,borg\n0,30,\n60,0,\n", [], r"no observations"),
        ("time,load,borg\n", [], r"no data rows"),
        ("time,torque,borg\n0,30,\n60,0,3\n", [], r"needs --mvt"),
        ("time,torque,borg\n0,30,\n60,0,3\n", ["--mvt", "20"], r"150 %MVC of --mvt 20"),
        ("time,load,borg\n0,30\n", [], r"line 2: 2 cells, but the header has 3"),
        (GOOD, ["--free", "F,slop"], r"unknown parameter 'slop' \(did you mean 'slope'\?\)"),
        (GOOD, ["--preset", "nobody"], r"unknown preset 'nobody'"),
        (GOOD, ["--set", "r=fast"], r"--set r: 'fast' is not a number"),
        (GOOD, ["--set", "F=-1"], r"Params.F must be positive"),
        (GOOD, ["--backend", "matlab"], r"invalid choice: 'matlab'"),
        (GOOD, ["--bounds", "F=0.1:0.01"], r"lower < upper"),
        (GOOD, ["--confidence", "95"], r"--confidence: must be in \(0, 1\)"),
        (GOOD, ["--plot", "fit.bmpx"], r"unknown image format 'bmpx'"),
        (GOOD, ["--out", "missing/fit.json"], r"the directory .*missing' does not exist"),
        (GOOD, ["--out", "data.csv"], r"is an input file; refusing to overwrite it"),
        # --quiet: a first run on a loaded machine (numba compiling) may print progress.
        (GOOD, ["--max-iter", "1", "--quiet"], r"the fit did not converge"),
        (GOOD, ["--free", "F,R,r,LD,LR,slope"], r"4 observations cannot determine 6"),
    ],
)
def test_bad_input_gives_one_line_and_status_2_and_writes_nothing(
    exe, tmp_path, content, args, message
):
    if content is not None:
        (tmp_path / "data.csv").write_text(content, encoding="utf-8")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    # Ask for both outputs, so that the test sees that neither is left behind.
    outputs = [] if "--out" in args else ["--out", "fit.json"]
    outputs += [] if "--plot" in args else ["--plot", "fit.png"]
    line = one_line_error(run(exe, "fit", "data.csv", *args, *outputs, cwd=tmp_path))
    assert line.startswith("threecc fit: error: ")
    assert re.search(message, line), line
    # No output, no temporary file, and the input untouched.
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_other_commands_reject_bad_input_in_one_line(exe, tmp_path):
    (tmp_path / "loads.csv").write_text("time,load\n0,30\n1,30\n", encoding="utf-8")
    cases = [
        (["endurance", "--load", "20,120"], r"threecc endurance: error: --load: 120 is outside"),
        (["endurance", "--load", "a"], r"--load: 'a' is not a number"),
        (["endurance"], r"the following arguments are required: --load"),
        (["simulate", "loads.csv", "--out", "loads.csv"], r"refusing to overwrite"),
        (["simulate", "loads.csv", "--method", "rk45"], r"invalid choice: 'rk45'"),
        (["frobnicate"], r"invalid choice: 'frobnicate'"),
    ]
    for args, message in cases:
        line = one_line_error(run(exe, *args, cwd=tmp_path))
        assert re.search(message, line), line
    assert (tmp_path / "loads.csv").read_text() == "time,load\n0,30\n1,30\n"


def test_an_internal_error_gives_status_1_and_one_line(tmp_path):
    # The real main() in a subprocess, with the simulator broken on purpose.
    code = (
        "import sys, threecc._simulate as s\n"
        "def broken(*a, **k): raise RuntimeError('kernel exploded\\nsecond line')\n"
        "s.simulate = broken\n"
        "from threecc.cli import main\n"
        "sys.exit(main(['simulate', 'loads.csv']))\n"
    )
    (tmp_path / "loads.csv").write_text("time,load\n0,30\n1,30\n", encoding="utf-8")
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])},
    )  # fmt: skip
    line = one_line_error(result, status=1)
    assert line == (
        "threecc simulate: internal error: RuntimeError: kernel exploded (please report it)"
    )
