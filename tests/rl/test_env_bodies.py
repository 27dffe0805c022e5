"""The generalist's training draws: bodies from a population, zones in reach, lateral ranges."""

import numpy as np
import pytest

import rl
from arm import population
from rl.layout import REACH_MARGIN, TrainingRegion

SPEC = "male:0.5,stature=1.50-1.95,mass=45-110"


def _resets(n: int, **kwargs):
    env = rl.PointingEnv(**kwargs)
    return [env.reset(seed=seed)[1] for seed in range(n)]


def test_bodies_are_drawn_from_the_distribution_one_per_episode():
    infos = _resets(60, bodies=SPEC)
    bodies = [info["anthropometry"] for info in infos]
    sexes = {a.sex for a in bodies}
    assert sexes == {"male", "female"}
    masses = np.array([a.body_mass for a in bodies])
    assert masses.min() >= 45 and masses.max() <= 110 and masses.std() > 10
    # De Leva's proportions: every segment the same fraction of one stature.
    for a in bodies:
        stature = a.upper_arm.length / population.LENGTH_RATIOS["upper_arm"]
        assert 1.50 <= stature <= 1.95
        for name in ("lower_arm", "hand"):
            assert getattr(a, name).length == pytest.approx(
                population.LENGTH_RATIOS[name] * stature, rel=1e-12
            )
    # The thesis's bodies (the default) have one set of segment lengths.
    lengths = {info["anthropometry"].upper_arm.length for info in _resets(10)}
    assert len(lengths) == 1


def test_the_sex_option_still_fixes_the_sex_with_a_body_distribution():
    env = rl.PointingEnv(bodies=SPEC, sex="female")
    assert {env.reset(seed=s)[1]["anthropometry"].sex for s in range(8)} == {"female"}


def _out_of_reach(env, seed):
    _, info = env.reset(seed=seed)
    core = env.unwrapped._core
    a = info["anthropometry"]
    # The nearest the fingertip comes: elbow flexed to 150°, by the law of cosines.
    upper, lower = a.upper_arm.length, a.lower_arm.length + a.hand.length
    nearest = np.sqrt(upper**2 + lower**2 - 2 * upper * lower * np.cos(np.radians(30.0)))
    k = core.task["n_targets"][0]
    distance = np.linalg.norm(core.targets[0, :k], axis=1)
    radius = core.radii[0, :k]
    too_far = distance - radius > a.arm_length - REACH_MARGIN + 1e-12
    too_near = distance + radius < nearest + REACH_MARGIN - 1e-12
    return bool(np.any(too_far)), bool(np.any(too_near))


def test_within_reach_redraws_zones_until_every_target_can_be_reached():
    short = "male:0,stature=1.50,mass=60"  # reach 0.636 m: many training circles are too far
    far = near = 0
    for seed in range(60):
        too_far, too_near = _out_of_reach(rl.PointingEnv(bodies=short), seed)
        far, near = far + too_far, near + too_near
        assert _out_of_reach(rl.PointingEnv(bodies=short, within_reach=True), seed) == (
            False,
            False,
        )
    # Without the option, the same draws put targets too far and too near.
    assert far > 5 and near > 2


def test_core_radii_are_half_the_widths():
    # _out_of_reach reads the core's radii: make sure they are the targets' half-widths.
    env = rl.PointingEnv(target_width=0.08)
    env.reset(seed=0)
    np.testing.assert_allclose(env.unwrapped._core.radii[0, :7], 0.04)


def test_a_lateral_range_is_drawn_and_a_given_zone_takes_its_middle():
    laterals = [info["zone"].lateral for info in _resets(30, lateral_offset=(-0.2, 0.1))]
    assert min(laterals) >= -0.2 and max(laterals) <= 0.1 and np.std(laterals) > 0.05
    env = rl.PointingEnv(lateral_offset=(-0.2, 0.1))
    _, info = env.reset(seed=0, options={"zone": (0.0, 0.4)})
    assert info["zone"].lateral == pytest.approx(-0.05)


def test_zone_ranges_replace_the_thesis_table():
    zones = [info["zone"] for info in _resets(30, zone_height=(0.1, 0.3), zone_distance=0.5)]
    assert all(0.1 <= z.height <= 0.3 and z.distance == 0.5 for z in zones)


def test_the_default_draws_are_the_thesis_draws():
    # The new options at their defaults draw exactly as before (same stream, same order).
    a = _resets(5)
    b = _resets(
        5,
        bodies="thesis",
        lateral_offset=0.0,
        zone_height=(-0.40, 0.20),
        zone_distance=(0.10, 0.70),
        within_reach=False,
    )
    for x, y in zip(a, b, strict=True):
        assert x["zone"] == y["zone"] and x["anthropometry"] == y["anthropometry"]
        np.testing.assert_array_equal(x["target"], y["target"])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"bodies": "thesis:24"}, "bodies"),
        ({"bodies": "male:0.5,n=3"}, "bodies"),
        ({"bodies": 3}, "bodies"),
        ({"within_reach": "yes"}, "within_reach"),
        ({"zone_distance": (-0.1, 0.5)}, "zone_distance"),
        ({"zone_height": (0.3, 0.1)}, "zone_height"),
        ({"lateral_offset": (0.0, float("nan"))}, "lateral_offset"),
    ],
)
def test_bad_training_draws_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rl.PointingEnv(**kwargs)


def test_the_training_region_of_a_body_distribution():
    region = TrainingRegion.from_env_kwargs(
        {"bodies": SPEC, "lateral_offset": [-0.2, 0.2], "zone_height": [-0.5, 0.3]}
    )
    assert region.lateral == (-0.2, 0.2) and region.height == (-0.5, 0.3)
    jang = population.named("jang-participant")
    assert region.body_outside(jang.anthropometry) == []
    # 1.95 m and 110 kg are the largest trained; a heavier or taller person is outside.
    giant = population.from_stature("male", 2.05, 120.0, 55.0)
    reasons = region.body_outside(giant.anthropometry)
    assert any("body mass" in r for r in reasons) and any("length" in r for r in reasons)
    # A distribution of men only has not trained any woman.
    men = TrainingRegion.from_env_kwargs({"bodies": "male:1,stature=1.50-1.95"})
    woman = population.named("average-woman").anthropometry
    assert men.body_outside(woman) == ["sex female (trained: male only)"]
    # Sideways: a target 0.2 + radius m left of the shoulder is at the edge of the range.
    edge = 0.2 + region.radius
    assert region.contains((0.4, edge - 0.01, 0.0), 0.1) == []
    assert region.contains((0.4, edge + 0.01, 0.0), 0.1) != []


def test_an_environment_drawing_bodies_is_checkpointed_and_continues_exactly():
    from rl import snapshot

    def make():
        return rl.PointingVectorEnv(3, bodies=SPEC, within_reach=True, lateral_offset=(-0.2, 0.2))

    env = make()
    env.reset(seed=5)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (40, 3, 4)).astype(np.float32)
    for a in actions[:20]:
        env.step(a)
    saved = snapshot.capture(env)
    restored = snapshot.restore(saved, make())
    for a in actions[20:]:
        obs, reward, *_ = env.step(a)
        obs2, reward2, *_ = restored.step(a)
        np.testing.assert_array_equal(obs, obs2)
        np.testing.assert_array_equal(reward, reward2)
