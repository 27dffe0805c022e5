"""threecc.fit: recovery on real and synthetic data, backend agreement, uncertainty, bad input."""

import warnings

import numpy as np
import pytest

from arm.mocap import read_jang2017_result
from threecc import IdentifiabilityWarning, Params, Recording, fit, simulate
from threecc._fit import _prepare
from threecc._fit_problem import Problem

THESIS = Params.preset("cheema2020")
OBSERVABLES = {"borg": 1.0, "MF": 1.0, "MA": 1.0, "MR": 1.0}


# --- data -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def jang():
    """Jang et al.'s recording as the fit sees it: the load held over the step ending at a frame.

    Their Euler step ending at frame i uses frame i's load (folder README); ``simulate`` holds
    ``load[i]`` over the step starting at sample i, so the same scheme is ``load[i + 1]``.
    """
    records = read_jang2017_result()
    t = records.t
    load = 100.0 * records.torque / 57.2
    held = np.append(load[1:], load[-1])
    MF, MA = records.MF, records.MA
    # float32 compartments sum to 100 only within ~1e-5: keep MA and MF, close the sum.
    return Recording(t, held, MF=MF, state0=(MA[0], MF[0], 100.0 - MA[0] - MF[0]))


def protocol(rests, level):
    """Pointing periods of 60 s at `level` %MVC separated by `rests` (s), then a rest."""
    t, load = [0.0], []
    for rest in rests:
        load += [level, 0.0]
        t += [t[-1] + 60.0, t[-1] + 60.0 + rest]
    load.append(0.0)
    return np.array(t), np.array(load)


def borg_recordings(seed, params=THESIS, slope=0.3, sigma=0.3, per_period=3, levels=(30.0, 45.0)):
    """The thesis's two groups (rests [20, 5, 15, 10] and [5, 10, 20, 15] s) at two loads,
    rated a few times per pointing period with Gaussian noise of `sigma` Borg units."""
    rng = np.random.default_rng(seed)
    recordings = []
    for rests, level in zip(([20, 5, 15, 10], [5, 10, 20, 15]), levels, strict=True):
        t, load = protocol(rests, level)
        times = np.sort(
            np.concatenate([t[2 * i] + rng.uniform(5.0, 60.0, per_period) for i in range(4)])
        )
        grid = np.union1d(t, times)
        MF = simulate(grid, load[np.searchsorted(t, grid, side="right") - 1], params).MF
        ratings = slope * MF[np.searchsorted(grid, times)] + rng.normal(0.0, sigma, times.size)
        recordings.append(Recording(t, load, borg=np.maximum(ratings, 0.0), t_obs=times))
    return recordings


def noisy_series(seed=1, n=3000, params=THESIS, sigma=0.5, dt=0.1):
    """A noisy MF series under a smoothly varying load with rests, from the exact simulator.

    The load is smooth on purpose: sample-to-sample load noise makes M_A graze the relaxation
    surface (M_A ~ TL) again and again, which puts kinks into the objective in L_D and r
    under the thesis's reading (see test_noisy_loads_make_the_objective_kinked).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    load = 25.0 + 15.0 * np.sin(t / 7.0)
    load[(t % 60.0) > 45.0] = 0.0
    MF = simulate(t, load, params).MF
    return Recording(t, load, MF=np.clip(MF + rng.normal(0.0, sigma, n), 0.0, 100.0))


# --- real data --------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["scipy", "casadi"])
def test_recovers_jang_parameters_from_their_fatigue_series(jang, backend):
    result = fit(
        jang,
        ["F", "R"],
        "jang2017",
        method="euler",
        backend=backend,
        start={"F": 0.03, "R": 0.001},  # far from the answer: 2x F and 0.45x R
    )
    assert result.success, result.message
    assert result.values["F"] == pytest.approx(0.0146, rel=0.01)
    assert result.values["R"] == pytest.approx(0.0022, rel=0.01)
    # The file holds float32 values: what is left is their rounding (and the README's 2e-4).
    assert result.rmse < 2e-4
    assert result.values["LD"] == 10.0 and result.values["r"] == 1.0


# --- synthetic recovery and the honesty of the error bars --------------------------------------


def test_borg_fit_intervals_cover_the_truth_in_most_seeds():
    free = ["F", "R", "r"]
    seeds = range(20)
    covered = dict.fromkeys(free, 0)
    z = {name: [] for name in free}
    for seed in seeds:
        result = fit(borg_recordings(seed), free, THESIS, start={"F": 0.01, "R": 0.005, "r": 3.0})
        assert result.success, result.message
        for name in free:
            truth = getattr(THESIS, name)
            low, high = result.ci[name]
            covered[name] += low <= truth <= high
            # The CI is built on the log scale, so the error of the log is what is Gaussian.
            z[name].append(
                np.log(result.values[name] / truth) * result.values[name] / result.stderr[name]
            )
            assert result.identifiable[name]
    for name in free:
        # 95 % intervals: P(16 or fewer of 20 covered) < 2 % if the intervals are honest.
        assert covered[name] >= 17, (name, covered[name])
        # Standardised errors spread like N(0, 1): their RMS is 1 within sampling error
        # (intervals far too wide or too narrow would move it well away).
        rms = float(np.sqrt(np.mean(np.square(z[name]))))
        assert 0.6 < rms < 1.6, (name, rms)


def test_duplicated_data_shrinks_the_covariance_by_the_hand_derived_factor():
    # Stacking the same m residuals twice: s'^2 = 2S/(2m - k) and J'^T J' = 2 J^T J, so the
    # covariance scales by (m - k) / (2m - k) and the estimate does not move.
    once = fit(borg_recordings(3), ["F", "R"], THESIS)
    twice = fit(borg_recordings(3) * 2, ["F", "R"], THESIS)
    m, k = once.residuals.size, 2
    for name in ("F", "R"):
        assert twice.values[name] == pytest.approx(once.values[name], rel=1e-7)
        ratio = (twice.stderr[name] / once.stderr[name]) ** 2
        assert ratio == pytest.approx((m - k) / (2 * m - k), rel=1e-5)


def test_observation_times_between_samples_equal_an_explicit_finer_grid():
    recordings = borg_recordings(4)
    merged = []
    for rec in recordings:
        grid = np.union1d(rec.t, rec.t_obs)
        load = rec.load[np.searchsorted(rec.t, grid, side="right") - 1]
        borg = np.full(grid.shape, np.nan)
        borg[np.searchsorted(grid, rec.t_obs)] = rec.borg
        merged.append(Recording(grid, load, borg=borg))
    a = fit(recordings, ["F", "R"], THESIS)
    b = fit(merged, ["F", "R"], THESIS)
    for name in ("F", "R"):
        assert a.values[name] == pytest.approx(b.values[name], rel=1e-9)
        assert a.stderr[name] == pytest.approx(b.stderr[name], rel=1e-6)


def test_only_the_ratio_of_noise_scales_matters():
    rec = noisy_series(n=600)
    both = Recording(rec.t, rec.load, MF=rec.MF, borg=0.3 * rec.MF)
    a = fit(both, ["F", "R"], THESIS, sigma={"MF": 1.0, "borg": 0.3})
    b = fit(both, ["F", "R"], THESIS, sigma={"MF": 10.0, "borg": 3.0})
    for name in ("F", "R"):
        assert a.values[name] == pytest.approx(b.values[name], rel=1e-8)
        assert a.stderr[name] == pytest.approx(b.stderr[name], rel=1e-6)
    assert set(a.rmse_by_kind) == {"MF", "borg"}


def test_predict_reproduces_the_fitted_residuals():
    result = fit(borg_recordings(5), ["F", "R"], THESIS)
    for i in range(2):
        mask = result.recording == i
        model = result.predict(result.times[mask], i, "borg")
        np.testing.assert_allclose(model - result.data[mask], result.residuals[mask], atol=1e-12)


# --- identifiability ------------------------------------------------------------------------


def test_r_without_any_relaxation_is_flagged_not_reported_with_a_tiny_error():
    # A load that only ever rises: M_A < TL throughout, r R never applies (thesis reading).
    t = np.linspace(0.0, 120.0, 121)
    load = np.linspace(10.0, 40.0, t.size)
    MF = simulate(t, load, THESIS).MF
    rng = np.random.default_rng(0)
    rec = Recording(t, load, MF=MF + rng.normal(0.0, 0.05, t.size).clip(-MF))
    with pytest.warns(IdentifiabilityWarning, match=r"\br\b.*do not depend"):
        result = fit(rec, ["F", "R", "r"], THESIS)
    assert not result.identifiable["r"]
    assert result.stderr["r"] == np.inf
    assert result.ci["r"] == (1.0, 1000.0)
    assert result.identifiable["F"] and np.isfinite(result.stderr["F"])
    assert np.isnan(result.covariance[2]).all()


def test_slope_and_fatigue_rate_traded_off_are_flagged():
    # At low loads M_A stays near TL whatever F, so M_F is nearly proportional to F and
    # Borg = slope M_F fixes only their product.
    with pytest.warns(IdentifiabilityWarning, match="relative standard error"):
        result = fit(borg_recordings(0, levels=(15.0, 20.0)), ["F", "R", "slope"], THESIS)
    assert not result.identifiable["F"] and not result.identifiable["slope"]
    assert result.identifiable["R"]
    product = result.values["F"] * result.values["slope"]
    assert product == pytest.approx(THESIS.F * 0.3, rel=0.05)
    # The intervals stay within the search bounds however wide.
    assert result.ci["slope"][1] <= 10.0 and result.ci["F"][0] >= 1e-6


def test_a_well_posed_fit_raises_no_identifiability_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdentifiabilityWarning)
        result = fit(borg_recordings(1), ["F", "R"], THESIS)
    assert all(result.identifiable.values())


# --- the two backends ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "free", "params", "kwargs"),
    [
        (lambda: borg_recordings(2), ["F", "R", "r"], THESIS, {}),
        (lambda: borg_recordings(6, per_period=6), ["F", "R", "slope"], THESIS, {}),
        (lambda: [noisy_series()], ["F", "R", "r", "LD"], THESIS, {}),
        (
            lambda: [noisy_series(params=THESIS.replace(recovery="rest"))],
            ["F", "R", "r"],
            THESIS.replace(recovery="rest"),
            {},
        ),
        (lambda: [noisy_series(n=4000, dt=0.05)], ["F", "R"], THESIS, {"method": "euler"}),
    ],
    ids=["borg-F-R-r", "borg-slope", "series-F-R-r-LD", "rest-reading", "euler"],
)
def test_backends_agree(make, free, params, kwargs):
    recordings = make()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentifiabilityWarning)
        a = fit(recordings, free, params, backend="scipy", **kwargs)
        b = fit(recordings, free, params, backend="casadi", **kwargs)
        c = fit(recordings, free, params, backend="casadi", hessian="gauss-newton", **kwargs)
    for result in (a, b, c):
        assert result.success, result.message
    for name in free:
        assert b.values[name] == pytest.approx(a.values[name], rel=1e-4)
        assert c.values[name] == pytest.approx(a.values[name], rel=1e-4)
        # SciPy's Jacobian is a central difference, CasADi's exact.
        assert b.stderr[name] == pytest.approx(a.stderr[name], rel=1e-3)


def test_backends_agree_with_the_optimum_on_a_bound(jang):
    # The Euler data have r = 1, the exact model fitted to them wants r < 1: r = 1 is active.
    rec = Recording(jang.t[:4000], jang.load[:4000], MF=jang.MF[:4000], state0=jang.state0)
    a = fit(rec, ["F", "R", "r"], "jang2017", backend="scipy", start={"r": 3.0})
    b = fit(rec, ["F", "R", "r"], "jang2017", backend="casadi", start={"r": 3.0})
    assert a.at_bound["r"] and b.at_bound["r"]
    for name in ("F", "R", "r"):
        assert b.values[name] == pytest.approx(a.values[name], rel=1e-4)


def test_casadi_model_and_its_derivatives_match_the_simulator():
    from threecc._fit_casadi import _Model

    rng = np.random.default_rng(7)
    n = 400
    t = np.cumsum(rng.uniform(0.01, 2.0, n)) - 0.5
    load = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0.0, 60.0, n))
    for recovery in ("active", "rest"):
        params = THESIS.replace(recovery=recovery)
        rec = Recording(t, load, MF=np.full(n, 1.0), MA=np.full(n, 1.0))
        for method in ("exact", "euler"):
            free = ("F", "R", "r", "LD", "LR")
            if method == "euler":
                rec = Recording(np.arange(n) * 0.02, load, MF=np.full(n, 1.0), MA=np.full(n, 1.0))
            series = (_prepare(rec, "test", OBSERVABLES),)
            problem = Problem(
                free, params, 0.3, np.full(5, -20.0), np.full(5, 20.0), series, method
            )
            q = np.log([getattr(params, name) for name in free])
            model = _Model(problem, exhaustion=method == "exact")
            e, J, D2 = model.residuals(q, 2)
            # Values: the CasADi discretisation is simulate(method=...) itself.
            np.testing.assert_allclose(e, problem.weighted_residuals(q), rtol=0, atol=1e-9)
            # First derivatives against central differences of the simulator (SciPy's path).
            step = 1e-6
            for j in range(len(free)):
                dq = np.zeros(len(free))
                dq[j] = step
                fd = (problem.weighted_residuals(q + dq) - problem.weighted_residuals(q - dq)) / (
                    2 * step
                )
                scale = max(1.0, np.max(np.abs(fd)))
                np.testing.assert_allclose(J[:, j], fd, rtol=0, atol=1e-6 * scale)
                # Second derivatives against central differences of the exact first ones.
                fd2 = (model.residuals(q + dq, 1)[1] - model.residuals(q - dq, 1)[1]) / (2 * step)
                scale = max(1.0, np.max(np.abs(fd2)))
                np.testing.assert_allclose(D2[:, :, j], fd2, rtol=0, atol=1e-6 * scale)


def test_noisy_loads_make_the_objective_kinked():
    # A property of the model, documented for users of fit(): with load noise, M_A sits at the
    # DRIVE equilibrium TL L_D / (L_D + F), 0.15 % under TL, and every small load drop grazes
    # RELAX, whose boosted recovery r R switches on or not as L_D moves that equilibrium.
    # One-sided slopes of the objective in log L_D then disagree: a kink, not rounding.
    rng = np.random.default_rng(1)
    t = np.arange(3000) * 0.1
    load = np.clip(25.0 + 15.0 * np.sin(t / 7.0) + rng.normal(0.0, 3.0, t.size), 0.0, 100.0)
    rec = Recording(t, load, MF=simulate(t, load, THESIS).MF + 0.5)
    series = (_prepare(rec, "kinks", OBSERVABLES),)
    problem = Problem(("LD",), THESIS, 0.3, np.array([-5.0]), np.array([5.0]), series, "exact")

    def cost(q):
        e = problem.weighted_residuals(np.array([q]))
        return 0.5 * float(e @ e)

    q = np.log(10.0) + np.linspace(-1e-3, 1e-3, 41)
    slopes = np.diff([cost(x) for x in q]) / np.diff(q)
    # Smooth: the slope changes by a steady amount per step (the curvature); a kink: a jump.
    change = np.diff(slopes)
    typical = np.median(change)
    assert np.max(np.abs(change - typical)) > 10.0 * abs(typical)


@pytest.mark.parametrize("LD", [10.0, 0.05, 0.01], ids=["real", "near-double", "complex"])
def test_casadi_limited_propagation_matches_the_kernel(LD):
    # LIMITED has a12 = -L_D: slow drives give complex eigenvalues (a damped oscillation).
    import casadi as ca

    from threecc._fit_casadi import _general
    from threecc._kernels import propagate
    from threecc._model import LIMITED, coefficients

    coef = coefficients(LIMITED, 60.0, 0.0146, 0.0022, 0.0165, LD, 10.0)
    half_gap = 0.5 * (coef[0] - coef[3])
    disc = half_gap**2 + coef[1] * coef[2]
    assert (disc < 0) == (LD == 0.01)
    for tau in (0.0, 0.02, 3.0, 400.0):
        expected = propagate(12.0, 45.0, *coef, tau)
        got = [float(ca.evalf(v)) for v in _general(12.0, 45.0, [ca.DM(c) for c in coef], tau)]
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-11)


def test_casadi_follows_the_resting_pool_running_out_inside_an_interval():
    # 80 %MVC held for 40 s fails at 17.5 s: M_F reaches 100 - TL inside a sample interval,
    # where the CasADi step finds the time by Newton's method.
    t = np.arange(0.0, 40.0, 0.5)
    load = np.full(t.size, 80.0)
    rec = Recording(t, load, MF=simulate(t, load, THESIS).MF)
    for backend in ("scipy", "casadi"):
        result = fit(rec, ["F", "R"], THESIS, backend=backend, start={"F": 0.02, "R": 0.003})
        assert result.success, result.message
        assert result.values["F"] == pytest.approx(THESIS.F, rel=1e-6)
        assert result.values["R"] == pytest.approx(THESIS.R, rel=1e-5)


def test_casadi_reports_a_switch_it_cannot_resolve_instead_of_a_wrong_fit():
    # Starting beyond the LIMITED equilibrium (M_F = 95 > 87 %MVC), M_F falls back through
    # 100 - TL = 94 inside the first interval: LIMITED -> DRIVE, which the step does not model.
    t = np.arange(0.0, 20.0, 1.0)
    load = np.full(t.size, 6.0)
    state0 = (0.0, 95.0, 5.0)
    rec = Recording(t, load, MF=simulate(t, load, THESIS, state0=state0).MF, state0=state0)
    assert fit(rec, ["F", "R"], THESIS).success
    result = fit(rec, ["F", "R"], THESIS, backend="casadi")
    assert not result.success
    assert "backend='scipy'" in result.message and "resting pool" in result.message


# --- behaviour of the API -----------------------------------------------------------------------


def test_callback_sees_every_evaluation_and_max_iter_stops():
    calls = []
    result = fit(
        borg_recordings(0), ["F", "R"], THESIS, callback=lambda n, rmse: calls.append((n, rmse))
    )
    assert [n for n, _ in calls] == list(range(1, result.nfev + 1))
    assert calls[-1][1] > 0.0
    short = fit(borg_recordings(0), ["F", "R"], THESIS, start={"F": 0.05}, max_iter=2)
    assert not short.success
    short = fit(
        borg_recordings(0), ["F", "R"], THESIS, start={"F": 0.05}, max_iter=1, backend="casadi"
    )
    assert not short.success and "iteration limit" in short.message


def test_result_holds_every_parameter_and_a_readable_summary():
    result = fit(borg_recordings(0), "F,R", "cheema2020", slope=0.25)
    assert set(result.values) == {"F", "R", "r", "LD", "LR", "slope"}
    assert result.values["slope"] == 0.25 and result.params.r == 7.5
    assert result.free == ("F", "R") and set(result.stderr) == {"F", "R"}
    text = result.summary()
    assert "F " in text and "95 % CI" in text and "fixed: r = 7.5" in text and "RMSE" in text
    assert len(result.trajectories) == 2 and result.names == ("recording 0", "recording 1")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"free": ["F", "G"]}, "unknown parameter 'G'"),
        ({"free": ["F", "F"]}, "twice"),
        ({"free": []}, "at least one"),
        ({"free": ["F", "slope"], "recordings": "series"}, "no Borg ratings"),
        ({"bounds": {"F": (0.1, 0.01)}}, "lower < upper"),
        ({"bounds": {"r": (0.5, 10.0)}, "free": ["r"]}, "must be >= 1"),
        ({"bounds": {"LD": (1.0, 2.0)}}, "not a free parameter"),
        ({"start": {"F": 5.0}}, "outside its bounds"),
        ({"start": {"F": -1.0}}, "positive"),
        ({"backend": "matlab"}, "backend must be one of"),
        ({"method": "rk4"}, "method must be one of"),
        ({"backend": "casadi", "method": "scipy"}, "supports method"),
        ({"confidence": 1.5}, "confidence"),
        ({"sigma": {"EMG": 1.0}}, "unknown observation"),
        ({"max_iter": 0}, "max_iter"),
        ({"hessian": "bfgs"}, "hessian"),
        ({"params": "nobody2099"}, "unknown preset"),
        ({"free": ["LD"], "method": "euler", "recordings": "fine"}, "search box reaches"),
        ({"free": ["F", "R", "r"], "recordings": "two"}, "cannot determine 3"),
        ({"recordings": []}, "non-empty"),
    ],
)
def test_bad_arguments_raise_value_errors_naming_them(kwargs, message):
    kwargs = dict(kwargs)
    which = kwargs.pop("recordings", "borg")
    t = np.arange(0.0, 61.0, 1.0)
    fine = np.arange(0.0, 10.0, 0.02)
    choices = {
        "borg": borg_recordings(0),
        "series": Recording(t, np.full(t.size, 30.0), MF=np.linspace(0.0, 5.0, t.size)),
        "fine": Recording(fine, np.full(fine.size, 30.0), MF=np.linspace(0.0, 1.0, fine.size)),
        "two": Recording([0.0, 10.0], [30.0, 0.0], borg=[np.nan, 1.0]),
    }
    recordings = choices[which] if isinstance(which, str) else which
    free = kwargs.pop("free", ["F", "R"])
    params = kwargs.pop("params", THESIS)
    with pytest.raises(ValueError, match=message):
        fit(recordings, free, params, **kwargs)


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        (([0.0, 1.0], [10.0, 10.0]), {}, "nothing is observed"),
        (([0.0, 1.0], [10.0, 10.0]), {"MF": [np.nan, np.nan]}, "nothing is observed"),
        (([0.0, 0.0], [10.0, 10.0]), {"MF": [1.0, 1.0]}, "strictly increasing"),
        (([0.0], [10.0]), {"MF": [1.0]}, "at least two"),
        (([0.0, 1.0], [10.0, 120.0]), {"MF": [1.0, 1.0]}, r"load\[1\] = 120"),
        (([0.0, 1.0], [10.0]), {"MF": [1.0, 1.0]}, "shape of t"),
        (([0.0, 1.0], [10.0, 10.0]), {"MF": [1.0, 101.0]}, r"MF\[1\] = 101"),
        (([0.0, 1.0], [10.0, 10.0]), {"borg": [1.0, -1.0]}, ">= 0"),
        (([0.0, 1.0], [10.0, 10.0]), {"borg": [1.0], "t_obs": [2.0]}, "within"),
        (([0.0, 1.0], [10.0, 10.0]), {"borg": [1.0, 2.0], "t_obs": [0.5]}, "shape of t_obs"),
        (([0.0, 1.0], [10.0, 10.0]), {"MF": [1.0, 2.0], "state0": (1.0, 2.0)}, "state0"),
        (([0.0, 1.0], [10.0, 10.0]), {"MF": ["a", 2.0]}, "numbers"),
    ],
)
def test_bad_recordings_raise_value_errors(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        Recording(*args, **kwargs)


def test_an_invalid_initial_state_fails_before_fitting():
    rec = Recording(
        [0.0, 10.0, 20.0], [30.0, 30.0, 0.0], borg=[np.nan, 1.0, 2.0], state0=(50.0, 60.0, -10.0)
    )
    with pytest.raises(ValueError, match="state0"):
        fit(rec, ["F"], THESIS)
