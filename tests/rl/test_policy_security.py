"""Files from elsewhere are data: policies, checkpoints and environment snapshots never run code.

Each loader gets a crafted file whose pickle would create a marker file when unpickled; the
payload must not run (the marker stays absent) and the error must say why.
"""

from __future__ import annotations

import io
import pickle

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rl import PointingVectorEnv, load_policy, snapshot
from rl.policy import ActorCritic, Policy, _policy_payload
from rl.ppo import PPO, PPOSettings
from rl.train import main, remove_stale_temporaries, state_dict, train


class _Payload:
    """Unpickling this creates `marker` (``open(marker, "w")``): harmless, but visible."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _network():
    return ActorCritic(3, 2, [-1.0, -1.0], [1.0, 1.0], hidden_units=8)


def _one_line_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err


# ---------------------------------------------------------------------------- policy files
def test_a_pickle_payload_in_a_policy_file_does_not_run(tmp_path):
    marker = tmp_path / "marker"
    torch.save({"format": "rl.ppo.policy/1", "x": _Payload(marker)}, tmp_path / "policy.pt")
    # The payload is real: a full unpickling does create the marker.
    pickle.loads(pickle.dumps(_Payload(tmp_path / "control")))
    assert (tmp_path / "control").exists()
    with pytest.raises(
        ValueError, match=r"holds pickled objects .*\(GLOBAL [\w.]*open\).*could run code"
    ):
        load_policy(tmp_path)
    assert not marker.exists()


def test_stealth_policy_a_valid_policy_plus_one_pickled_extra_is_refused(tmp_path):
    marker = tmp_path / "marker"
    payload = _policy_payload(_network())
    Policy(_network()).save(tmp_path / "clean.pt")
    load_policy(tmp_path / "clean.pt")  # the same policy without the extra loads
    payload["notes"] = _Payload(marker)
    torch.save(payload, tmp_path / "policy.pt")
    with pytest.raises(ValueError, match=r"not loaded.*GLOBAL"):
        load_policy(tmp_path / "policy.pt")
    assert not marker.exists()


def test_a_raw_pickle_is_not_a_policy_and_does_not_run(tmp_path):
    marker = tmp_path / "marker"
    (tmp_path / "policy.pt").write_bytes(pickle.dumps(_Payload(marker), protocol=2))
    with pytest.raises(ValueError, match="not loaded"):
        load_policy(tmp_path / "policy.pt")
    assert not marker.exists()


def test_the_shipped_policy_loads_weights_only():
    from validation.protocol import SHIPPED_POLICY

    payload = torch.load(SHIPPED_POLICY / "policy.pt", weights_only=True)
    assert payload["format"] == "rl.ppo.policy/1"
    assert load_policy(SHIPPED_POLICY).observation_size == 30  # the human-like user
    assert load_policy(SHIPPED_POLICY.with_name("pointing-3cc-r-thesis")).observation_size == 26


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda p: p.update(config=None), r"'config' must be a dict"),
        (lambda p: p["config"].pop("hidden_units"), r"config\['hidden_units'\] is missing"),
        (lambda p: p["config"].update(obs_size="3"), r"config\['obs_size'\] is missing or mis"),
        (lambda p: p["config"].update(normalize_obs=1), r"config\['normalize_obs'\]"),
        (lambda p: p.update(state_dict=[1, 2]), r"'state_dict' must be a dict of tensors"),
        (lambda p: p["state_dict"].pop("action_low"), r"lacks 'action_low'"),
        (lambda p: p["config"].update(obs_size=5), r"weights do not fit its config"),
        (lambda p: p.pop("config"), r"'config' must be a dict"),
    ],
)
def test_policy_files_with_bad_entries_give_one_line_errors(tmp_path, change, message):
    payload = _policy_payload(_network())
    change(payload)
    torch.save(payload, tmp_path / "policy.pt")
    with pytest.raises(ValueError, match=message) as caught:
        load_policy(tmp_path / "policy.pt")
    assert "\n" not in str(caught.value)


# ---------------------------------------------------------------------------- checkpoints
SETTINGS = PPOSettings(
    env_id="Pendulum-v1",
    num_envs=2,
    num_steps=16,
    total_steps=64,
    minibatch_size=16,
    update_epochs=1,
)


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "stopped"
    return train(SETTINGS, run, max_updates=1, progress=False)


def test_a_checkpoint_is_tensors_and_plain_values(stopped_run):
    state = torch.load(stopped_run / "checkpoint.pt", weights_only=True)
    assert state["envs"]["format"] == snapshot.FORMAT


def test_a_pickle_payload_in_a_checkpoint_does_not_run(stopped_run, tmp_path, capsys):
    marker = tmp_path / "marker"
    run = tmp_path / "run"
    run.mkdir()
    state = torch.load(stopped_run / "checkpoint.pt", weights_only=True)
    state["envs"] = _Payload(marker)  # what a cloudpickled environment would be
    torch.save(state, run / "checkpoint.pt")
    err = _one_line_exit_2(["--resume", str(run), "--no-progress"], capsys)
    assert "not loaded" in err and "could run code" in err
    assert not marker.exists()
    # A policy loader reading the same checkpoint refuses it too.
    with pytest.raises(ValueError, match="not loaded"):
        load_policy(run / "checkpoint.pt")
    assert not marker.exists()


def test_a_checkpoint_without_settings_gives_one_line(stopped_run, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    state = torch.load(stopped_run / "checkpoint.pt", weights_only=True)
    del state["settings"]
    torch.save(state, run / "checkpoint.pt")
    err = _one_line_exit_2(["--resume", str(run), "--no-progress"], capsys)
    assert "holds no settings" in err
    state["settings"] = {"no_such_setting": 1}
    torch.save(state, run / "checkpoint.pt")
    err = _one_line_exit_2(["--resume", str(run), "--no-progress"], capsys)
    assert "settings are invalid" in err and "no_such_setting" in err


def test_a_checkpoint_with_a_malformed_snapshot_gives_one_line(stopped_run, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    state = torch.load(stopped_run / "checkpoint.pt", weights_only=True)
    state["envs"]["root"] = {"kind": "object", "id": 0, "type": "os.system", "state": {}}
    torch.save(state, run / "checkpoint.pt")
    err = _one_line_exit_2(["--resume", str(run), "--no-progress"], capsys)
    assert "os.system" in err


def test_stale_temporaries_of_a_killed_write_are_removed_at_resume(stopped_run, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("checkpoint.pt", "settings.json", "run.json", "metrics.csv"):
        (run / name).write_bytes((stopped_run / name).read_bytes())
    stale = run / ".checkpoint.pt.0123456789ab.tmp"
    stale.write_bytes(b"half a checkpoint")
    other = run / "notes.tmp"  # not a temporary of ours: kept
    other.write_text("mine")
    assert remove_stale_temporaries(run) == [stale]
    stale.write_bytes(b"half a checkpoint")
    assert main(["--resume", str(run), "--max-updates", "1", "--no-progress"]) == 0
    assert not stale.exists() and other.exists()


# ---------------------------------------------------------------------------- snapshots
def _pointing(n=3, **kwargs):
    return PointingVectorEnv(n, max_episode_steps=25, **kwargs)


def _actions(n, steps, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (steps, n, 4))


def _through_a_file(tree):
    buffer = io.BytesIO()
    torch.save(tree, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=True)


def test_a_restored_pointing_batch_continues_bit_for_bit_through_resets():
    envs = _pointing()
    envs.reset(seed=3)
    for a in _actions(3, 10):
        envs.step(a)
    restored = snapshot.restore(_through_a_file(snapshot.capture(envs)), _pointing())
    # 40 more steps: every environment truncates (25 steps) and resets at least once.
    for a in _actions(3, 40, seed=1):
        expected, got = envs.step(a), restored.step(a)
        for x, y in zip(expected[:4], got[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(expected[4]["fatigue"].MF, got[4]["fatigue"].MF)
    assert restored._core.anthropometry[0] is restored._core.arms[0].anthropometry


def test_new_array_and_plain_attributes_are_picked_up_without_change():
    # What the environment's authors add (activation and noise arrays, new options) travels.
    envs = _pointing()
    envs.reset(seed=0)
    envs._core.activation_state = np.arange(12.0).reshape(3, 4)
    envs._core.noise_options = {"sigma": 0.1, "kind": "signal-dependent", "on": (True, None)}
    fresh = _pointing()
    restored = snapshot.restore(_through_a_file(snapshot.capture(envs)), fresh)
    assert restored is fresh
    np.testing.assert_array_equal(restored._core.activation_state, np.arange(12.0).reshape(3, 4))
    assert restored._core.noise_options == envs._core.noise_options


def test_a_state_saved_by_another_layout_of_the_core_is_refused():
    # A checkpoint of older code holds the core's state under other names (no `task` record):
    # restoring it would leave the fresh core's task as it is, so it must fail instead.
    envs = _pointing()
    envs.reset(seed=0)
    tree = snapshot.capture(envs)
    core = envs._core
    del core.task
    with pytest.raises(ValueError, match="has no task: it was saved by another version"):
        snapshot.restore(_through_a_file(snapshot.capture(envs)), _pointing())
    assert snapshot.restore(_through_a_file(tree), _pointing())._core.task.shape == (3,)


def test_an_attribute_of_an_unknown_type_fails_loudly_naming_it():
    envs = _pointing()
    envs.reset(seed=0)
    envs._core.mystery = object()
    with pytest.raises(ValueError, match=r"root\._core\.mystery: a builtins\.object cannot"):
        snapshot.capture(envs)
    envs._core.mystery = [np.zeros(3, dtype=object)]
    with pytest.raises(ValueError, match=r"root\._core\.mystery\[0\]: dtype object is not"):
        snapshot.capture(envs)


def test_ppo_refuses_to_checkpoint_what_it_cannot_save_as_data():
    agent = PPO(None, SETTINGS)
    agent.envs.envs[0].unwrapped.mystery = io.BytesIO()
    with pytest.raises(ValueError, match=r"cannot be checkpointed.*mystery.*BytesIO"):
        state_dict(agent)


def _structured_node(
    dtype="<f8", name="x", shape=None, fields=None, twice=False, aligned=False, data=None
):
    """A structured array node of two float64 records (field "x"), with one part crafted."""
    field = {"name": name, "dtype": dtype, "shape": []}
    return {
        "kind": "structured",
        "id": 0,
        "fields": [field, field] if twice else [field] if fields is None else fields,
        "aligned": aligned,
        "shape": [2] if shape is None else shape,
        "data": [bytes(16)] * (2 if twice else 1) if data is None else data,
        "writeable": True,
    }


@pytest.mark.parametrize(
    ("root", "message"),
    [
        ({"kind": "record", "id": 0, "type": "os.system", "fields": {}}, "not allow-listed"),
        ({"kind": "evil"}, "unknown node kind 'evil'"),
        (
            {"kind": "ndarray", "id": 0, "dtype": "|O", "shape": [1], "data": b"", "writeable": 1},
            "not a plain numeric",
        ),
        (
            {
                "kind": "ndarray",
                "id": 0,
                "dtype": "<f8",
                "shape": [2],
                "data": b"1",
                "writeable": 1,
            },
            "needs 16 bytes",
        ),
        ({"kind": "enum", "type": "os.Enum", "value": 1}, "not allow-listed"),
        ({"kind": "generator", "id": 0, "bit_generator": "Evil", "state": {}}, "not allow-listed"),
        ({"kind": "ref", "id": 7}, "not restored yet"),
        ({"kind": "list", "id": 0}, "KeyError"),
        (_structured_node(dtype="|O"), "not a plain numeric"),
        (_structured_node(dtype="[('x', '<f8')]"), "unknown dtype"),
        (_structured_node(name=3), "names must be non-empty strings"),
        (_structured_node(name=""), "names must be non-empty strings"),
        (_structured_node(fields=[]), "non-empty list of dicts"),
        (_structured_node(twice=True), "invalid structured dtype"),
        (_structured_node(shape=[-1]), "list of sizes"),
        (_structured_node(shape=[1 << 62]), "needs 36893488147419103232 bytes"),
        (_structured_node(aligned=1), "True or False"),
        (_structured_node(data=[b"1234567"]), "needs 16 bytes"),
        (_structured_node(data=[]), "one per field"),
    ],
)
def test_crafted_snapshots_are_refused(root, message):
    with pytest.raises(ValueError, match=message):
        snapshot.restore({"format": snapshot.FORMAT, "root": root})


def test_a_snapshot_into_an_environment_built_otherwise_is_refused():
    envs = _pointing()
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="fresh environment has"):
        snapshot.restore(snapshot.capture(envs), PPO(None, SETTINGS).envs)


_DTYPES = st.sampled_from(["<f8", "<f4", "<i8", "<i4", "|u1", "|b1", "<c16", ">f8"])
_ARRAYS = _DTYPES.flatmap(
    lambda dtype: hnp.arrays(np.dtype(dtype), hnp.array_shapes(min_dims=0, max_dims=3))
)
_PLAIN = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=5)
    | st.floats(width=32).map(np.float32)
    | st.integers(-(2**63), 2**63 - 1).map(np.int64)
)
_DATA = st.recursive(
    _PLAIN | _ARRAYS,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.tuples(inner, inner)
        | st.dictionaries(st.text(max_size=3) | st.integers(), inner, max_size=3)
    ),
    max_leaves=10,
)


def _same(a, b):
    assert type(a) is type(b)
    if isinstance(a, np.ndarray | np.generic):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes()  # bit for bit, NaN payloads included
    elif isinstance(a, list | tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same(x, y)
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for key in a:
            _same(a[key], b[key])
    elif isinstance(a, float) and a != a:
        assert b != b
    else:
        assert a == b


@settings(max_examples=60, deadline=None)
@given(_DATA)
def test_plain_data_round_trips_bit_for_bit_through_a_weights_only_file(value):
    _same(snapshot.restore(_through_a_file(snapshot.capture(value))), value)


def test_shared_objects_stay_shared_views_stay_views_and_generators_continue():
    rng = np.random.default_rng(5)
    rng.random(3)
    array = np.arange(12.0)
    fortran = np.asfortranarray(np.arange(6.0).reshape(2, 3))
    value = {
        "a": array,
        "b": [array, rng],
        "c": rng,
        "rows": array.reshape(3, 4)[::-1, 1::2],
        "column": fortran[:, 1],
    }
    restored = snapshot.restore(_through_a_file(snapshot.capture(value)))
    assert restored["a"] is restored["b"][0] and restored["c"] is restored["b"][1]
    assert restored["c"].random() == rng.random()
    np.testing.assert_array_equal(restored["rows"], value["rows"])
    np.testing.assert_array_equal(
        restored["column"], [1.0, 4.0]
    )  # column 1 of [[0, 1, 2], [3, 4, 5]]
    restored["a"][5] = -1.0  # the view sees its base change, as before
    assert restored["rows"][1, 0] == -1.0  # row 1, column 1 of the 3 x 4 array


def test_a_crafted_view_cannot_reach_outside_its_base():
    tree = snapshot.capture(np.arange(4.0)[1:])
    tree["root"]["offset"] = 1 << 20
    with pytest.raises(ValueError, match="does not fit its base"):
        snapshot.restore(tree)


def test_structured_arrays_round_trip_field_by_field_and_custom_layouts_are_refused():
    packed = np.zeros((2, 2), [("a", "<i4"), ("b", "?", (2,)), ("c", ">f8")])
    packed["a"] = [[1, -2], [3, 4]]
    packed["b"][0, 1] = True
    packed["c"] = np.nan
    aligned = np.zeros(3, np.dtype([("hit", "?"), ("target", "<f8", (3,))], align=True))
    aligned["target"] = np.arange(9.0).reshape(3, 3)
    aligned["hit"] = [True, False, True]
    one = np.array((1.5, 7), dtype=[("x", "<f8"), ("n", "<i8")])  # 0-d: one record
    value = {"packed": packed, "aligned": aligned, "one": one, "view": aligned["target"]}
    restored = snapshot.restore(_through_a_file(snapshot.capture(value)))
    for key in ("packed", "aligned", "one"):
        assert restored[key].dtype == value[key].dtype
        assert restored[key].shape == value[key].shape
        for name in value[key].dtype.names:  # bit for bit, field by field (not the padding)
            assert restored[key][name].tobytes() == value[key][name].tobytes()
    restored["aligned"]["target"][1, 2] = -1.0  # a field's view stays a view of the record
    assert restored["view"][1, 2] == -1.0
    custom = np.dtype({"names": ["a"], "formats": ["<f8"], "offsets": [8], "itemsize": 16})
    with pytest.raises(ValueError, match=r"root\['x'\]: structured dtype .* layout of its own"):
        snapshot.capture({"x": np.zeros(2, custom)})
    titled = np.dtype([(("a title", "a"), "<f8")])
    with pytest.raises(ValueError, match="has a title"):
        snapshot.capture(np.zeros(2, titled))
    with pytest.raises(ValueError, match="view of another is not stored"):
        snapshot.capture(packed[1:])
    nested = np.dtype([("inner", [("x", "<f8")])])
    with pytest.raises(ValueError, match="not a plain numeric"):
        snapshot.capture(np.zeros(2, nested))
