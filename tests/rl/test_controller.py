"""The human-like controller: activation dynamics, motor noise, costs, and target layouts."""

import math

import numpy as np
import pytest

import arm
from rl import PointingEnv, PointingVectorEnv
from rl._core import MODELS

PERSON = arm.Anthropometry.thesis()
HOLD = {"pointing": [30.0], "rests": [], "switch_time": 1.3}


def _env(**kwargs):
    base = {"model": "thesis", "random_initial_fatigue": False}
    env = PointingEnv(**{**base, **kwargs})
    env.reset(seed=0, options={"anthropometry": PERSON, "schedule": HOLD, "zone": (0.0, 0.4)})
    return env


def test_activation_follows_its_time_constants_up_and_down():
    # From rest, a held action a: u(t) = a (1 - exp(-t / tau_up)); the torque applied over the
    # k-th period is u's mean over it. Then the action 0: u decays with tau_down.
    tau_up, tau_down, dt, a = 0.03, 0.05, 0.05, 0.6
    env = _env(activation_time=tau_up, deactivation_time=tau_down)
    applied = []
    for _ in range(6):
        applied.append(env.step(np.array([0.0, 0.0, 0.0, a]))[4]["applied_torque"][3])
    for t_end, value in zip(dt * np.arange(1, 7), applied, strict=True):
        t0 = t_end - dt
        # Mean of a (1 - exp(-t / tau)) over [t0, t_end], by hand.
        mean = a - a * tau_up / dt * (math.exp(-t0 / tau_up) - math.exp(-t_end / tau_up))
        assert value == pytest.approx(mean, rel=1e-12)
    u_off = a * (1 - math.exp(-6 * dt / tau_up))  # the activation when the action drops to 0
    falling = []
    for _ in range(4):
        falling.append(env.step(np.zeros(4))[4]["applied_torque"][3])
    for k, value in enumerate(falling):
        t0, t_end = k * dt, (k + 1) * dt
        mean = u_off * tau_down / dt * (math.exp(-t0 / tau_down) - math.exp(-t_end / tau_down))
        assert value == pytest.approx(mean, rel=1e-12)
    # The joint torque is the applied fraction of the elbow's MVT.
    info = env.step(np.zeros(4))[4]
    assert info["applied_torque"][3] > 0  # still decaying, never a jump to the action


def test_without_activation_the_action_is_the_torque():
    env = _env()
    info = env.step(np.array([0.2, -0.3, 0.1, 2.0]))[4]  # clipped at the MVT
    np.testing.assert_array_equal(info["applied_torque"], [0.2, -0.3, 0.1, 1.0])


@pytest.mark.parametrize(("signal", "constant"), [(0.103, 0.0), (0.0, 0.05), (0.103, 0.05)])
def test_motor_noise_has_its_stated_statistics(signal, constant):
    # Held action a = 0.5 (no activation dynamics, so the applied torque is the noisy action):
    # mean a, standard deviation sqrt((signal * a)^2 + constant^2), independent between steps.
    n, steps, a = 32, 100, 0.5
    envs = PointingVectorEnv(
        n, model="thesis", signal_noise=signal, constant_noise=constant, stagger_starts=False
    )
    envs.reset(seed=3, options={"schedule": HOLD, "zone": (0.0, 0.4)})
    action = np.full((n, 4), a, dtype=np.float32)
    samples = np.array([envs.step(action)[4]["applied_torque"] for _ in range(steps)])
    x = samples.reshape(-1)
    sd = math.hypot(signal * a, constant)
    # 12,800 draws: the sample mean's standard error is sd / 113, the sample SD's about sd / 160.
    assert x.mean() == pytest.approx(a, abs=5 * sd / 113)
    assert x.std() == pytest.approx(sd, rel=5 / 160)
    lag1 = np.corrcoef(samples[1:, :, 0].ravel(), samples[:-1, :, 0].ravel())[0, 1]
    assert abs(lag1) < 0.05  # 3,200 pairs: standard error 0.018


def test_noise_is_reproducible_and_batch_equals_single():
    kwargs = {"signal_noise": 0.103, "constant_noise": 0.02, "stagger_starts": False}
    batch = PointingVectorEnv(3, **kwargs)
    batch.reset(seed=5)
    singles = [PointingEnv(signal_noise=0.103, constant_noise=0.02) for _ in range(3)]
    for i, env in enumerate(singles):
        env.reset(seed=5 + i)
    rng = np.random.default_rng(0)
    for _ in range(300):  # past one block of drawn noise (256 steps)
        actions = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        obs, _, _, _, info = batch.step(actions)
        for i, env in enumerate(singles):
            o, _, _, _, single = env.step(actions[i])
            np.testing.assert_array_equal(single["applied_torque"], info["applied_torque"][i])
            np.testing.assert_array_equal(o, obs[i])


def test_human_model_defaults_and_overrides():
    env = PointingEnv()
    assert env.observation_space.shape == (30,)
    core = env._core
    for name, value in MODELS["human"].items():
        assert getattr(core, name) == value
    thesis = PointingEnv(model="thesis", control_cost=5.0)
    assert thesis.observation_space.shape == (26,)
    assert thesis._core.control_cost == 5.0 and thesis._core.change_cost == 0.0
    with pytest.raises(ValueError, match="model"):
        PointingEnv(model="person")
    with pytest.raises(ValueError, match="activation_time and deactivation_time"):
        PointingEnv(activation_time=0.03, deactivation_time=0.0)
    with pytest.raises(ValueError, match="hit_speed"):
        PointingEnv(hit_speed=0.0)
    with pytest.raises(ValueError, match="control_cost"):
        PointingEnv(control_cost=-1.0)
    with pytest.raises(ValueError, match="hit_bonus"):
        PointingEnv(hit_bonus=-0.5)
    with pytest.raises(ValueError, match="observe_width"):
        PointingEnv(observe_width="yes")


def test_observe_width_shows_the_shown_targets_width_and_zero_at_rest():
    widths = np.array([0.02, 0.07, 0.15])
    layout = {"positions": [[0.4, 0.0, 0.0], [0.4, 0.1, 0.0], [0.4, 0.0, 0.1]], "widths": widths,
              "order": [0, 1, 2]}  # fmt: skip
    schedule = {"switch_time": 0.5, "pointing": [1.5], "rests": [1.0]}
    env = PointingEnv(observe_width=True)
    assert env.observation_space.shape == (31,)
    obs, _ = env.reset(seed=0, options={"targets": layout, "schedule": schedule})
    seen = [obs[-1]]
    for _ in range(49):
        obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        seen.append(obs[-1])
    # 10 steps of 0.05 s per target, then the rest; observations show the next step's target.
    expected = np.r_[np.repeat(widths, 10), np.zeros(20)].astype(np.float32)
    np.testing.assert_array_equal(np.array(seen[:50]), expected[:50])


def test_costs_in_the_reward_are_recomputed_from_info():
    env = _env(control_cost=30.0, change_cost=300.0)
    rng = np.random.default_rng(1)
    before = np.zeros(4)
    for _ in range(20):
        _, reward, _, _, info = env.step(rng.uniform(-0.5, 0.5, 4))
        u = info["applied_torque"]
        assert info["cost_control"] == pytest.approx(30.0 * np.mean(u**2), rel=1e-12)
        assert info["cost_change"] == pytest.approx(300.0 * np.mean((u - before) ** 2), rel=1e-12)
        thesis = 0.01 * (100 * info["reward_pointing"] + 0.01 * info["reward_fatigue"])
        assert reward == pytest.approx(thesis - info["cost_control"] - info["cost_change"])
        before = u


def test_a_layout_presents_its_targets_in_order_with_their_sizes():
    positions = [[0.45, 0.0, 0.0], [0.45, 0.25, 0.0], [0.45, -0.2, 0.1]]
    env = PointingEnv(model="thesis")
    schedule = {"pointing": [2.0, 1.0], "rests": [1.0], "switch_time": 0.5}
    options = {
        "targets": {"positions": positions, "widths": [0.05, 0.2, 0.1], "order": [2, 0]},
        "schedule": schedule,
        "anthropometry": PERSON,
    }
    _, info = env.reset(seed=0, options=options)
    np.testing.assert_array_equal(env.targets, positions)
    shown, radius = [], []
    for _ in range(80):
        *_, truncated, info = env.step(np.zeros(4))
        shown.append(info["target_index"])
        radius.append(env._core.outputs["radius"][0])
        if truncated:
            break
    # 0.5 s per target (10 steps): 2, 0, 2, 0 in the first period, a rest, 2, 0 again.
    assert shown == [2] * 10 + [0] * 10 + [2] * 10 + [0] * 10 + [-1] * 20 + [2] * 10 + [0] * 10
    assert radius[:10] == [0.05] * 10 and radius[10:20] == [0.025] * 10
    with pytest.raises(ValueError, match="needs options\\['schedule'\\]"):
        env.reset(options={"targets": options["targets"]})
    with pytest.raises(ValueError, match="replaces options \\['zone'\\]"):
        env.reset(options={**options, "zone": (0.0, 0.4)})
    bad = {**options["targets"], "order": [3]}
    with pytest.raises(ValueError, match="indices 0 to 2"):
        env.reset(options={**options, "targets": bad})
    with pytest.raises(ValueError, match="widths"):
        env.reset(options={**options, "targets": {**options["targets"], "widths": [0.1, 0.1]}})


def test_a_hit_inside_the_target_counts_with_a_size_of_its_own():
    # A target 1 cm wide, its centre 4 mm above the fingertip of the still, hanging arm.
    env = PointingEnv(model="thesis", random_initial_fatigue=False)
    _, info = env.reset(
        seed=0,
        options={
            "anthropometry": PERSON,
            "q": [0.0, 0.0, 0.0, 0.0],
            "schedule": {"pointing": [5.0], "rests": []},
        },
    )
    tip = info["fingertip"]
    env.reset(
        seed=0,
        options={
            "anthropometry": PERSON,
            "q": [0.0, 0.0, 0.0, 0.0],
            "schedule": {"pointing": [5.0], "rests": []},
            "targets": {
                "positions": [tip + np.array([0.0, 0.0, 0.004])],
                "widths": [0.01],
                "order": [0],
            },
        },
    )
    info = env.step(np.zeros(4))[4]
    assert info["distance"] < 0.005 and info["hit"]


def test_drawn_amplitudes_and_widths_stay_in_their_ranges():
    env = PointingEnv(amplitude=(0.2, 0.4), target_width=(0.02, 0.2))
    widths, amplitudes = [], []
    for seed in range(200):
        env.reset(seed=seed, options={"anthropometry": PERSON})
        core = env._core
        widths.append(2 * core.radii[0, 0])
        # The targets' vertical extent: from the top (cos 0) to cos(6π/7) = -cos(π/7) of the
        # radius, so the amplitude is that over (1 + cos(π/7)) / 2.
        amplitudes.append(np.ptp(core.targets[0, :7, 2]) * 2 / (1 + math.cos(math.pi / 7)))
    widths, amplitudes = np.array(widths), np.array(amplitudes)
    assert widths.min() >= 0.02 and widths.max() <= 0.2
    # Log-uniform: half the draws below the geometric mean sqrt(0.02 * 0.2) = 0.063.
    assert 0.4 < np.mean(widths < math.sqrt(0.02 * 0.2)) < 0.6
    assert amplitudes.min() >= 0.2 - 1e-12 and amplitudes.max() <= 0.4 + 1e-12
    assert 0.4 < np.mean(amplitudes < 0.3) < 0.6  # uniform
    with pytest.raises(ValueError, match="low <= high"):
        PointingEnv(target_width=(0.2, 0.1))
