"""`rl.PointingVectorEnv`: the batch reproduces single environments; vector API and autoreset."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from rl import PointingEnv, PointingVectorEnv

SHORT = {"schedule": {"pointing": [1.5], "rests": [0.5]}, "initial_fatigue": "random"}


def test_batch_reproduces_single_environments_seeded_seed_plus_i():
    n, steps = 3, 40
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.2, 1.2, (steps, n, 4))
    batch = PointingVectorEnv(n, effort="3cc-r", stagger_starts=False)
    obs_b, info_b = batch.reset(seed=100)
    singles = [PointingEnv(effort="3cc-r") for _ in range(n)]
    obs_s = [env.reset(seed=100 + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs_b, np.array(obs_s))
    for k in range(steps):
        obs_b, rew_b, term_b, trunc_b, info_b = batch.step(actions[k])
        for i, env in enumerate(singles):
            obs, rew, term, trunc, info = env.step(actions[k, i])
            np.testing.assert_array_equal(obs_b[i], obs)
            assert rew_b[i] == rew and term_b[i] == term and trunc_b[i] == trunc
            np.testing.assert_array_equal(info_b["fatigue"].MF[i], info["fatigue"].MF)
            np.testing.assert_array_equal(info_b["target_load"][i], info["target_load"])
            assert info_b["resting"][i] == info["resting"]
            np.testing.assert_equal(info_b["distance"][i], info["distance"])


# The entries of a step's info (rl.PointingEnv's docs; a batch adds a "_" mask for each).
STEP_INFO = {
    "distance": float,
    "hit": bool,
    "resting": bool,
    "target": np.ndarray,
    "target_index": int,
    "time": float,
    "shoulder_torque": np.ndarray,
    "target_load": np.ndarray,
    "fatigue": tuple,
    "effort": float,
    "reward_pointing": float,
    "reward_fatigue": float,
    "cost_control": float,
    "cost_change": float,
    "reward_shaping": float,
    "selected": bool,
    "applied_torque": np.ndarray,
    "fingertip": np.ndarray,
    "q": np.ndarray,
    "v": np.ndarray,
}


def test_step_info_has_the_documented_entries_of_plain_types_and_a_batch_agrees():
    n = 2
    actions = np.random.default_rng(1).uniform(-1, 1, (30, n, 4))
    batch = PointingVectorEnv(n, selection_bonus=5.0, stagger_starts=False)
    batch.reset(seed=5)
    singles = [PointingEnv(selection_bonus=5.0) for _ in range(n)]
    for i, env in enumerate(singles):
        env.reset(seed=5 + i)
    for a in actions:
        *_, info_b = batch.step(a)
        assert set(info_b) == set(STEP_INFO) | {"_" + key for key in STEP_INFO}
        for i, env in enumerate(singles):
            *_, info = env.step(a[i])
            assert set(info) == set(STEP_INFO)
            for key, kind in STEP_INFO.items():
                assert isinstance(info[key], kind), key
                if key != "fatigue":
                    np.testing.assert_array_equal(info_b[key][i], info[key])
            assert not np.shares_memory(info["target"], env.unwrapped._core.outputs)
    assert info_b["reward_shaping"].any() and info_b["cost_control"].all()


@pytest.mark.parametrize(("model", "size"), [("thesis", 26), ("human", 30)])
def test_spaces_and_info_shapes(model, size):
    envs = PointingVectorEnv(5, model=model)
    assert envs.observation_space.shape == (5, size)
    assert envs.action_space.shape == (5, 4)
    assert envs.single_observation_space.dtype == np.float32
    obs, info = envs.reset(seed=1)
    assert obs.shape == (5, size) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert reward.shape == terminated.shape == truncated.shape == (5,)
    assert info["shoulder_torque"].shape == (5, 3)
    assert info["target_load"].shape == (5, 6)
    assert info["fatigue"].MA.shape == (5, 6)
    assert info["applied_torque"].shape == (5, 4)
    assert info["_distance"].all()


def test_same_step_autoreset_returns_the_final_observation():
    envs = PointingVectorEnv(2, max_episode_steps=7, autoreset_mode=AutoresetMode.SAME_STEP)
    envs.reset(seed=3, options=SHORT)
    reference = PointingEnv()
    reference.reset(seed=3, options=SHORT)
    zero = np.zeros((2, 4))
    for _ in range(7):
        obs, _, _, truncated, info = envs.step(zero)
        last, *_ = reference.step(np.zeros(4))
    assert truncated.all()
    np.testing.assert_array_equal(info["final_obs"][0], last)
    assert info["_final_obs"].all()
    # The new episode continues the environment's generator, like a single env's next reset.
    first, _ = reference.reset(options=SHORT)
    np.testing.assert_array_equal(obs[0], first)
    obs, _, _, truncated, _ = envs.step(zero)
    assert not truncated.any()


def test_schedule_end_truncates_and_next_step_mode_resets_on_the_next_call():
    envs = PointingVectorEnv(2, autoreset_mode="NextStep", dt=0.1, stagger_starts=False)
    envs.reset(seed=0, options=[SHORT, None])
    zero = np.zeros((2, 4))
    for _ in range(19):
        _, _, _, truncated, _ = envs.step(zero)
        assert not truncated.any()
    _, _, _, truncated, _ = envs.step(zero)  # the 2 s schedule of env 0 is over
    assert truncated.tolist() == [True, False]
    _, reward, _, truncated, _ = envs.step(zero)
    assert reward[0] == 0.0 and not truncated.any()
    assert envs._core.task["steps"].tolist() == [0, 21]


def _episode_ends(envs, steps):
    """Step indices (1-based) at which each environment's episodes were truncated."""
    ends = [[] for _ in range(envs.num_envs)]
    zero = np.zeros((envs.num_envs, 4))
    for k in range(1, steps + 1):
        truncated = envs.step(zero)[3]
        for i in np.flatnonzero(truncated):
            ends[i].append(k)
    return ends


def test_staggered_starts_spread_first_episodes_then_keep_the_time_limit():
    n, limit = 12, 20
    envs = PointingVectorEnv(n, max_episode_steps=limit, dt=0.1)
    envs.reset(seed=5)
    ends = _episode_ends(envs, 3 * limit)
    firsts = [e[0] for e in ends]
    assert all(1 <= f <= limit for f in firsts)
    assert len(set(firsts)) > n // 2  # spread, not synchronous
    for e in ends:  # after the first, every episode runs the full limit
        assert np.all(np.diff(e) == limit)
    again = PointingVectorEnv(n, max_episode_steps=limit, dt=0.1)
    again.reset(seed=5)
    assert _episode_ends(again, limit) == [[f] for f in firsts]  # reproducible from the seed


def test_without_staggering_or_with_a_schedule_episodes_end_together():
    limit = 15
    plain = PointingVectorEnv(4, max_episode_steps=limit, dt=0.1, stagger_starts=False)
    plain.reset(seed=1)
    assert _episode_ends(plain, limit) == [[limit]] * 4
    scheduled = PointingVectorEnv(4, max_episode_steps=limit, dt=0.1)
    scheduled.reset(seed=1, options={"schedule": {"pointing": [5.0], "rests": [5.0]}})
    assert _episode_ends(scheduled, limit) == [[limit]] * 4


def test_make_vec_uses_the_batched_entry_point():
    envs = gym.make_vec(
        "rl/MidAirPointing-v0",
        num_envs=4,
        vectorization_mode="vector_entry_point",
        effort="instantaneous",
    )
    assert isinstance(envs.unwrapped, PointingVectorEnv)
    assert envs.unwrapped._core.effort == "instantaneous"
    envs.reset(seed=0)
    envs.step(np.zeros((4, 4)))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps"),
        ({"num_envs": 2, "autoreset_mode": "sometimes"}, "autoreset_mode"),
        ({"num_envs": 2, "stagger_starts": "yes"}, "stagger_starts"),
        ({"num_envs": 2, "effort": "x"}, "effort"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PointingVectorEnv(**kwargs)


def test_bad_actions_and_options():
    envs = PointingVectorEnv(2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros(4))
    bad = np.zeros((2, 4))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        envs.step(bad)
    with pytest.raises(ValueError, match="options"):
        envs.reset(seed=0, options=[None])
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=[1, 2, 3])
