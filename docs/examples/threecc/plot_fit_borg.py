"""
Fitting fatigue parameters to Borg ratings
==========================================

A study asks people to point in mid-air and, now and then, to rate their exertion on the Borg
CR10 scale. Which 3CC-r parameters explain those ratings, and how well do the ratings pin them
down? :func:`threecc.fit` answers both: it finds the parameters that minimise the squared
difference between the ratings and the model's estimate ``slope * M_F``
(:func:`threecc.borg`), and reports a standard error and a confidence interval for each.

Here the "study" is simulated, so the answer is known: the thesis's shoulder parameters
(F = 0.0146, R = 0.0022, r = 7.5). Two groups point at 12 %MVC (a light mid-air task: Jang et
al.'s recording stays below 17 %MVC) for four periods of 60 s, with
the thesis's rest orders ([20, 5, 15, 10] s and [5, 10, 20, 15] s), and give three ratings per
period at random times, with rating noise of 0.3 Borg units. The two groups are two
:class:`threecc.Recording` objects sharing the fitted parameters. Ratings fall between the load
samples; ``t_obs`` places them exactly, the load being held between samples.

The shaded band is the spread of the model over parameter sets drawn from the fit's covariance
(on the log scale, as the intervals are built): how much the predicted rating is in doubt. It
leans below the fitted curve because the recovery rates are known only within a factor of
about two: on the log scale a faster recovery (which lowers ``M_F``) is as likely as a slower
one, but the faster one moves the curve further.
"""

import warnings

import matplotlib.pyplot as plt
import numpy as np

from threecc import IdentifiabilityWarning, Params, Recording, fit, simulate

truth = Params.preset("cheema2020")
slope, noise = 0.3, 0.3
rng = np.random.default_rng(2020)


def protocol(rests, level=12.0):
    """Sample times and held loads: 60 s at `level` %MVC, then each rest, then rest."""
    t, load = [0.0], []
    for rest in rests:
        load += [level, 0.0]
        t += [t[-1] + 60.0, t[-1] + 60.0 + rest]
    return np.array(t), np.array([*load, 0.0])


recordings = []
for name, rests in (("G1", [20, 5, 15, 10]), ("G2", [5, 10, 20, 15])):
    t, load = protocol(rests)
    times = np.sort(np.concatenate([t[2 * i] + rng.uniform(5, 60, 3) for i in range(4)]))
    grid = np.union1d(t, times)
    MF = simulate(grid, load[np.searchsorted(t, grid, side="right") - 1], truth).MF
    ratings = slope * MF[np.searchsorted(grid, times)] + rng.normal(0.0, noise, times.size)
    recordings.append(Recording(t, load, borg=ratings.clip(0.0), t_obs=times, name=name))

# %%
# The fit: F, R and r free, starting far from the truth; L_D, L_R and the slope fixed.

result = fit(recordings, ["F", "R", "r"], truth, start={"F": 0.005, "R": 0.01, "r": 2.0})
print(result.summary())
for name in result.free:
    low, high = result.ci[name]
    print(f"{name}: truth {getattr(truth, name):g} in [{low:.4g}, {high:.4g}]")

# The CasADi backend solves the same least-squares problem with exact derivatives.
other = fit(
    recordings, ["F", "R", "r"], truth, start={"F": 0.005, "R": 0.01, "r": 2.0}, backend="casadi"
)
print("largest relative difference between the backends:",
      max(abs(other.values[n] / result.values[n] - 1) for n in result.free))  # fmt: skip

# %%
# Data, fitted model with its uncertainty, residuals.

draws = rng.multivariate_normal(
    np.log([result.values[n] for n in result.free]),
    result.covariance / np.outer(*[[result.values[n] for n in result.free]] * 2),
    size=200,
)
fig, axes = plt.subplots(
    3,
    1,
    figsize=(8, 7.5),
    sharex=True,
    layout="constrained",
    gridspec_kw={"height_ratios": [3, 3, 2]},
)
for i, (rec, colour) in enumerate(zip(recordings, ["C0", "C1"], strict=True)):
    ax = axes[i]
    t = np.linspace(rec.t[0], rec.t[-1], 600)
    grid = np.union1d(rec.t, t)  # the load's steps and the plotted times
    load = rec.load[np.searchsorted(rec.t, grid, side="right") - 1]
    band = []
    for draw in np.exp(draws):
        params = truth.replace(**dict(zip(result.free, draw, strict=True)))
        band.append(slope * simulate(grid, load, params).MF[np.searchsorted(grid, t)])
    low, high = np.percentile(band, [2.5, 97.5], axis=0)
    ax.fill_between(t, low, high, color=colour, alpha=0.3, lw=0, label="95 % band")
    ax.plot(t, result.predict(t, i), color=colour, label="fitted model")
    ax.plot(t, slope * simulate(grid, load, truth).MF[np.searchsorted(grid, t)], "k:", lw=1,
            label="truth")  # fmt: skip
    ax.plot(rec.t_obs, rec.borg, "o", color=colour, label="ratings")
    for start, end in zip(rec.t[1::2], rec.t[2::2], strict=False):
        ax.axvspan(start, end, color="0.9", lw=0)
    ax.set_ylabel(f"{rec.name}: Borg CR10")
    ax.legend(ncols=4, fontsize="small", loc="upper left")
    mask = result.recording == i
    axes[2].plot(result.times[mask], result.residuals[mask], "o", color=colour, label=rec.name)
axes[0].set_title("ratings and fitted 3CC-r (grey: rests)")
axes[2].axhline(0.0, color="0.5", lw=0.8)
axes[2].set_ylabel("residual")
axes[2].set_xlabel("time (s)")
axes[2].legend(fontsize="small")

# %%
# Asking for more than the data can tell: with only the first pointing period, which has no
# rest, nothing depends on the rest factor r. The fit says so instead of inventing a value.

first = []
for rec in recordings:
    early = rec.t_obs <= 60.0
    first.append(Recording(rec.t[:2], rec.load[:2], borg=rec.borg[early], t_obs=rec.t_obs[early]))
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always", IdentifiabilityWarning)
    short = fit(first, ["F", "r"], truth)
print(caught[0].message)
print("identifiable:", short.identifiable, "standard errors:", short.stderr)
