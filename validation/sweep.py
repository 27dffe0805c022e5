"""The naturalness-accuracy sweep of the thesis (§5.2, Fig. 5.3): retrain per τ_F and measure.

Every point of the sweep is one effort model (``"3cc-r"`` or ``"instantaneous"``) and one
fatigue tolerance τ_F of the reward ``ρ_F = exp(-Effort²/τ_F²)``. For each, a PPO agent is
trained from scratch (:func:`rl.train.train`) and evaluated on the protocol in the four zones
(:func:`validation.evaluate.evaluate`): the median distance to the target, the median time to
reach it and the naturalness η. The thesis sweeps τ_F from 0 to 0.5 in steps of 0.02
(:data:`THESIS_TAU_F`, 26 values, 52 trainings with both effort models) and reports the sweet
spot 0.1 <= τ_F <= 0.18 for 3CC-r and 0.16-0.18 for instantaneous effort.

Fifty-two trainings outgrow one machine, so the grid τ_F × effort model runs on
`Ray Tune <https://docs.ray.io/en/latest/tune/>`_ (the optional ``cluster`` extra), one trial
per point: a local Ray instance by default, a cluster given its address. Tune schedules the
trials on the free CPUs, retries a failed one (``retries`` times, its ``FailureConfig``) and
keeps the experiment's state in ``<out>/tune/``; the sweep itself keeps:

- ``<out>/points/<key>.json``: each finished point's record (JSON, written atomically from
  Tune's results); a rerun with the same configuration skips these points;
- ``<out>/runs/<key>/``: the point's run folder (policy, learning curve, metrics), written by
  the trial itself: on a cluster, ``out`` must be a folder every node sees (as Tune's storage
  must be). A training cut short continues from its checkpoint (:func:`rl.train.resume`, bit
  for bit), and a finished training is evaluated without training it again;
- a driver killed mid-sweep is continued by the next run with the same points: Tune restores
  its experiment (``Tuner.restore``), so trials that had finished are not run again and the
  others start again (from their training checkpoints); failed points are tried again;
- SIGTERM and SIGHUP stop the sweep as Ctrl-C does (Tune saves its state and stops the trials,
  the local Ray instance is shut down).

The files in ``out`` are data, so a sweep folder from elsewhere is safe to continue: point
records are read as JSON and checked, checkpoints with ``torch.load(weights_only=True)``
(:func:`rl.train.resume`; a damaged or foreign one restarts its point). Tune's experiment state
is pickled, so it is restored only when this user started it at this very folder (a random id
in ``<out>/tune/sweep.json`` that a record outside ``out``, in ``$XDG_STATE_HOME/midair-fatigue/
sweeps/``, names); any other is deleted and its points run as a new experiment. A local Ray
instance (no ``address``) listens on 127.0.0.1 only. A grid holds at most :data:`MAX_TAU_VALUES`
τ_F values.

``<out>/sweep.csv`` holds one row per finished point and ``<out>/sweep.png`` the Fig. 5.3-style
figure: median distance and median time to reach against η, per effort model, the Pareto front
of each (no other point of that model is as natural and at least as accurate) marked.

Command line: ``python -m validation sweep --out results/sweep`` (``--help`` for the options).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import json
import math
import os
import secrets
import shutil
import signal
import socket
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from threecc.command_line import UsageError, check_output_folder, json_object
from threecc.files import atomic_path, save_figure, write_text
from validation.metrics import NATURALNESS_TERMS, normalised_speed

__all__ = [
    "EFFORTS",
    "THESIS_TAU_F",
    "SweepConfig",
    "SweepPoint",
    "SweepResult",
    "add_parser",
    "pareto_front",
    "plot_sweep",
    "read_sweep_csv",
    "run_point",
    "run_sweep",
    "tau_grid",
]

#: The effort models of the environment's reward, in the order the sweep runs them.
EFFORTS = ("3cc-r", "instantaneous")
#: Decimals kept of each τ_F (grids are rounded to them, so 0.1 + 0.2 is 0.3).
TAU_DECIMALS = 6
#: Most τ_F values in one sweep (each is a training per effort model; the thesis has 26).
MAX_TAU_VALUES = 1000
POINT_FORMAT = "validation.sweep.point/1"
EXPERIMENT_FORMAT = "validation.sweep.experiment/1"
#: Name of the Tune experiment in ``<out>/tune/``.
EXPERIMENT = "sweep"
#: Columns of ``sweep.csv`` that measure time, so differ between otherwise identical sweeps.
TIMING_COLUMNS = ("train_s", "eval_s")
MEASURES = ("distance", "time_to_reach", "hit_rate", "d_E", "phi_E", "phi_A", "v_A")


def tau_grid(start: float, stop: float, step: float) -> tuple[float, ...]:
    """τ_F values from `start` to `stop` inclusive in steps of `step`, rounded to 6 decimals.

    Parameters
    ----------
    start, stop : float
        First and last value, ``0 <= start <= stop``. `stop` is included when it lies on the
        grid (within 1e-9 of a step).
    step : float
        Spacing, > 0.

    Returns
    -------
    tuple of float

    Raises
    ------
    ValueError
        If a bound is negative or not finite, `stop` < `start`, `step` <= 0, or the grid
        holds more than :data:`MAX_TAU_VALUES` values.

    Examples
    --------
    >>> tau_grid(0.0, 0.1, 0.02)
    (0.0, 0.02, 0.04, 0.06, 0.08, 0.1)
    >>> len(THESIS_TAU_F)
    26
    """
    for name, value in (("start", start), ("stop", stop), ("step", step)):
        if not (isinstance(value, int | float) and math.isfinite(value)):
            raise ValueError(f"tau grid {name} must be a finite number, got {value!r}")
    if start < 0:
        raise ValueError(f"tau grid start must be >= 0, got {start}")
    if stop < start:
        raise ValueError(f"tau grid stop must be >= start = {start}, got {stop}")
    if step <= 0:
        raise ValueError(f"tau grid step must be > 0, got {step}")
    # The tolerance keeps a stop that lies on the grid despite rounding (0.3 / 0.1 = 2.999...).
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count > MAX_TAU_VALUES:
        raise ValueError(
            f"the tau grid {start:g} to {stop:g} in steps of {step:g} has {count:.3g} values; "
            f"a sweep takes at most {MAX_TAU_VALUES} (each is one training per effort model)"
        )
    return tuple(round(start + k * step, TAU_DECIMALS) for k in range(count))


#: The thesis's grid: τ_F = 0, 0.02, ..., 0.5.
THESIS_TAU_F = tau_grid(0.0, 0.5, 0.02)


@dataclass(frozen=True)
class SweepPoint:
    """One point of the sweep: an effort model and a τ_F.

    Raises
    ------
    ValueError
        If `effort` is not one of :data:`EFFORTS` or `tau_f` is negative or not finite.
    """

    effort: str
    tau_f: float

    def __post_init__(self) -> None:
        if self.effort not in EFFORTS:
            raise ValueError(f"effort must be one of {', '.join(EFFORTS)}, got {self.effort!r}")
        if not (isinstance(self.tau_f, int | float) and math.isfinite(self.tau_f)):
            raise ValueError(f"tau_f must be a finite number, got {self.tau_f!r}")
        if self.tau_f < 0:
            raise ValueError(f"tau_f must be >= 0, got {self.tau_f}")
        object.__setattr__(self, "tau_f", round(float(self.tau_f), TAU_DECIMALS))

    @property
    def key(self) -> str:
        """File-name key, e.g. ``"3cc-r_tau0.1"``."""
        return f"{self.effort}_tau{self.tau_f:.{TAU_DECIMALS}g}"

    def __str__(self) -> str:
        return f"{self.effort} tau_f={self.tau_f:g}"


@dataclass(frozen=True)
class SweepConfig:
    """What every point shares: the training settings and the evaluation.

    Attributes
    ----------
    settings : rl.PPOSettings
        Training settings; each point replaces ``env_kwargs["effort"]`` and
        ``env_kwargs["tau_f"]`` and runs with ``torch_threads=1`` (one core per worker).
    per_zone : int
        Evaluation subjects per zone (the thesis: 5, so 20 agents per point).
    eval_seed : int
        Seed of the evaluation subjects (the same people for every point).
    group : {"G1", "G2"}
        Rest group of the evaluation schedule.
    checkpoint_every : int, optional
        Also checkpoint the training after every this many updates; by default only
        :func:`rl.train.train`'s time-based checkpoints (what an interrupted point can lose).
    second_stage : dict, optional
        ``{"env_kwargs": {...}, "total_steps": N}``: after the first training, a second one
        warm-started from its policy with these environment options added (not ``effort`` or
        ``tau_f``, which stay the point's) for N steps, the rest of the settings the same; the
        point is the second stage's agent (the human-like user's recipe, docs/pointing_agent.rst).
    """

    settings: Any = None
    per_zone: int = 5
    eval_seed: int = 2020
    group: str = "G1"
    checkpoint_every: int | None = None
    second_stage: dict | None = None

    def __post_init__(self) -> None:
        from rl import PPOSettings

        settings = PPOSettings() if self.settings is None else self.settings
        if not isinstance(settings, PPOSettings):
            raise ValueError(f"settings must be an rl.PPOSettings, got {type(settings).__name__}")
        env_kwargs = {k: v for k, v in settings.env_kwargs.items() if k not in ("effort", "tau_f")}
        settings = dataclasses.replace(settings, env_kwargs=env_kwargs, torch_threads=1)
        object.__setattr__(self, "settings", settings)
        if not (isinstance(self.per_zone, int) and self.per_zone >= 1):
            raise ValueError(f"per_zone must be an integer >= 1, got {self.per_zone!r}")
        if self.group not in ("G1", "G2"):
            raise ValueError(f"group must be 'G1' or 'G2', got {self.group!r}")
        every = self.checkpoint_every
        if every is not None and not (isinstance(every, int) and every >= 1):
            raise ValueError(f"checkpoint_every must be an integer >= 1 or None, got {every!r}")
        stage = self.second_stage
        if stage is not None:
            shape = "{'env_kwargs': {...}, 'total_steps': N}"
            if not (isinstance(stage, dict) and set(stage) == {"env_kwargs", "total_steps"}):
                raise ValueError(f"second_stage must be {shape}, got {stage!r}")
            kwargs, steps = stage["env_kwargs"], stage["total_steps"]
            if not isinstance(kwargs, dict) or {"effort", "tau_f"} & set(kwargs):
                raise ValueError(
                    "second_stage env_kwargs must be a JSON object without effort or tau_f "
                    f"(the point's), got {kwargs!r}"
                )
            if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
                raise ValueError(f"second_stage total_steps must be an integer >= 1, got {steps!r}")
            # Both stages' settings are checked now, not when a point starts.
            dataclasses.replace(settings, env_kwargs={**env_kwargs, **kwargs}, total_steps=steps)
            object.__setattr__(self, "second_stage", json.loads(json.dumps(stage)))

    def settings_for(self, point: SweepPoint):
        """The training settings of `point`."""
        env_kwargs = {**self.settings.env_kwargs, "effort": point.effort, "tau_f": point.tau_f}
        return dataclasses.replace(self.settings, env_kwargs=env_kwargs)

    def second_settings_for(self, point: SweepPoint, init_policy: str | os.PathLike):
        """The settings of `point`'s second stage, warm-started from ``init_policy``."""
        first = self.settings_for(point)
        stage = self.second_stage
        if stage is None:
            raise ValueError("this configuration has no second stage")
        return dataclasses.replace(
            first,
            env_kwargs={**first.env_kwargs, **stage["env_kwargs"]},
            total_steps=stage["total_steps"],
            init_policy=os.fspath(init_policy),
        )

    def fingerprint(self) -> dict[str, Any]:
        """The configuration as plain JSON values: points saved under another one are not reused.

        ``checkpoint_every`` is left out: it changes when a run is saved, not its results.
        ``second_stage`` is there only when set, so one-stage sweeps keep their fingerprints.
        """
        fingerprint: dict[str, Any] = {
            "settings": self.settings.to_dict(),
            "evaluation": {"per_zone": self.per_zone, "seed": self.eval_seed, "group": self.group},
        }
        if self.second_stage is not None:
            fingerprint["second_stage"] = self.second_stage
        return json.loads(json.dumps(fingerprint))


# ----------------------------------------------------------------------------------------------
# One point
# ----------------------------------------------------------------------------------------------
def run_point(point: SweepPoint, config: SweepConfig, run_dir: str | os.PathLike) -> dict:
    """Train and evaluate one point; the function each trial runs.

    Continues an interrupted training in `run_dir` from its checkpoint, reuses a finished one,
    and starts afresh otherwise (also when the folder holds a start that never reached its first
    checkpoint, or a checkpoint of other settings).

    Parameters
    ----------
    point : SweepPoint
    config : SweepConfig
    run_dir : path-like
        Run folder of the training (created); with a second stage, its folders ``stage-1``
        and ``stage-2``.

    Returns
    -------
    dict
        The point's record (JSON values): ``effort``, ``tau_f``, ``overall`` and ``zones``
        (:meth:`validation.metrics.Summary.as_dict` of all agents and per zone),
        ``total_steps``, ``train_s`` (training wall time over all its sessions, s), ``eval_s``
        (s), ``host``, ``git_revision`` (of the training, from its ``run.json``).
    """
    import torch

    run_dir = Path(run_dir)
    settings = config.settings_for(point)
    # One core per point, also in the driver (backend "local"): the small matrix products of a
    # policy call run several times slower on two threads when another process holds a core.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _train_and_evaluate(point, config, settings, run_dir)
    finally:
        torch.set_num_threads(threads)


def _train_and_evaluate(point: SweepPoint, config: SweepConfig, settings, run_dir: Path) -> dict:
    from rl import load_policy
    from rl.train import read_metrics, resume, train
    from validation.evaluate import evaluate

    options: dict[str, Any] = {"progress": False}
    if config.checkpoint_every is not None:
        options["checkpoint_every"] = config.checkpoint_every

    def finish(settings, run_dir: Path) -> list[dict]:
        """Train `settings` in `run_dir` (or continue or reuse what is there); its metrics."""
        if not (run_dir / "policy.pt").is_file():
            resumed = False
            if (run_dir / "checkpoint.pt").is_file():
                with contextlib.suppress(ValueError):  # unreadable, other settings: start again
                    resume(run_dir, settings=settings, **options)
                    resumed = True
            if not resumed:
                shutil.rmtree(run_dir, ignore_errors=True)
                train(settings, run_dir, **options)
        (run_dir / "checkpoint.pt").unlink(missing_ok=True)  # the policy is all it needs now
        return read_metrics(run_dir / "metrics.csv")

    if config.second_stage is None:
        stages = [finish(settings, run_dir)]
    else:
        first = run_dir / "stage-1"
        stages = [finish(settings, first)]
        settings = config.second_settings_for(point, first / "policy.pt")
        run_dir = run_dir / "stage-2"
        stages.append(finish(settings, run_dir))
    tic = time.perf_counter()
    evaluation = evaluate(
        load_policy(run_dir / "policy.pt"),
        env_kwargs=settings.env_kwargs,
        per_zone=config.per_zone,
        seed=config.eval_seed,
        group=config.group,
        progress=False,
    )
    eval_s = time.perf_counter() - tic
    return {
        "effort": point.effort,
        "tau_f": point.tau_f,
        "overall": evaluation.overall.as_dict(),
        "zones": {zone: summary.as_dict() for zone, summary in evaluation.zones.items()},
        "total_steps": sum(int(m[-1]["steps"]) for m in stages if m),
        "train_s": sum(float(m[-1]["time_s"]) for m in stages if m),
        "eval_s": eval_s,
        "host": socket.gethostname(),
        "git_revision": _git_revision(run_dir / "run.json"),
    }


def _git_revision(run_json: Path) -> str | None:
    """The training's revision from its ``run.json`` (None if absent or unreadable)."""
    try:
        return json.loads(run_json.read_text()).get("git_revision")
    except (OSError, ValueError, AttributeError):
        return None


PointFunction = Callable[[SweepPoint, SweepConfig, str], dict]


def _checked_record(record: Any) -> dict:
    """`record` if it has every measure (a point function's result), else ValueError."""
    overall = record.get("overall") if isinstance(record, dict) else None
    if not isinstance(overall, dict):
        raise ValueError("the point's record has no 'overall' dict of measures")
    missing = [m for m in (*MEASURES, "naturalness") if m not in overall]
    if missing:
        raise ValueError(f"the point's record lacks the measures {', '.join(missing)}")
    return record


def _trial(params: dict, *, point_fn: PointFunction, config: SweepConfig, out: str, run: str):
    """The Tune trainable: one point, its record reported as JSON (the numbers exactly).

    `run` names the sweep run that started the trial: a result of an earlier run (restored by
    ``Tuner.restore``) is a point that was not run again.
    """
    import numba
    import torch
    from ray import tune

    torch.set_num_threads(1)
    numba.set_num_threads(1)
    point = SweepPoint(**params["point"])
    record = _checked_record(point_fn(point, config, str(Path(out) / "runs" / point.key)))
    o = record["overall"]
    # The record travels as a JSON string: Tune's loggers need not handle its nested dicts,
    # and the driver reads plain data. The numbers beside it are for Tune's progress table.
    tune.report(
        {
            "record": json.dumps(record),
            "run": run,
            "naturalness": float(o["naturalness"]),
            "distance": float(o["distance"]),
        }
    )


def _trial_dirname(trial: Any) -> str:
    return SweepPoint(**trial.config["point"]).key


# ----------------------------------------------------------------------------------------------
# Ray: a local instance on loopback only, or a cluster
# ----------------------------------------------------------------------------------------------
#: Ray's switch between its cluster mode (a node announces, and its gRPC servers listen on, the
#: machine's network address: all interfaces) and its single-machine mode (the loopback
#: address), the default on Windows and macOS. Read by Ray when a node starts.
_RAY_CLUSTER_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@contextlib.contextmanager
def _ray(address: str | None, num_cpus: int | None):
    """Ray for the sweep's trials: the instance already started, a cluster, or a local one.

    A local instance is shut down on leaving; one started with ``ray.init`` before the sweep
    is used as it is and left running.
    """
    try:
        import ray
    except ImportError:
        raise ValueError(
            "backend 'ray' needs Ray Tune: pip install 'midair-fatigue[cluster]', "
            "or use backend 'local'"
        ) from None
    import logging

    if address is not None:
        _check_reachable(address)
    owner = not ray.is_initialized()
    if owner:
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": logging.WARNING,
        }
        if address is None:
            # Points exchange only small results: a small object store is plenty.
            options |= {"num_cpus": num_cpus, "object_store_memory": 256 * 2**20}
        local = _loopback_only(ray) if address is None else contextlib.nullcontext()
        try:
            with local:
                ray.init(address=address, **options)
        # Ray raises a bare Exception when its node does not come up in time (an overloaded
        # machine): one line for the user as for its other errors.
        except Exception as error:
            where = address or "a local instance"
            raise ValueError(f"cannot start Ray on {where}: {error}") from None
    try:
        yield
    finally:
        if owner:
            ray.shutdown()


@contextlib.contextmanager
def _loopback_only(ray: Any):
    """Start a local Ray instance that listens on 127.0.0.1 only (GCS, raylet, agents, workers).

    ``ray.init(_node_ip_address="127.0.0.1")`` does not do it (Ray replaces a loopback address
    by the machine's); its single-machine mode does, on every platform. The switch is set while
    the instance starts: its processes inherit it, and the caller's environment is restored.
    """
    from ray._private import ray_constants

    previous = os.environ.get(_RAY_CLUSTER_SWITCH)
    previous_constant = getattr(ray_constants, "ENABLE_RAY_CLUSTER", None)
    os.environ[_RAY_CLUSTER_SWITCH] = "0"
    ray_constants.ENABLE_RAY_CLUSTER = False  # read when ray.init picks the node's address
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(_RAY_CLUSTER_SWITCH, None)
        else:
            os.environ[_RAY_CLUSTER_SWITCH] = previous
        if previous_constant is not None:
            ray_constants.ENABLE_RAY_CLUSTER = previous_constant


@contextlib.contextmanager
def _stop_on_signals():
    """Turn SIGTERM and SIGHUP into SIGINT while the sweep runs: they stop it as Ctrl-C does.

    During ``Tuner.fit`` Tune's own SIGINT handler saves the experiment and stops the trials;
    outside it, SIGINT raises KeyboardInterrupt. Either way the local Ray instance is shut down
    instead of being left behind. SIGKILL cannot be caught: then Ray's fate sharing stops its
    GCS and raylet at once and its workers within seconds; its agents notice after a minute or
    two and exit by themselves.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread
        return

    def interrupt(signum: int, frame: Any) -> None:
        os.kill(os.getpid(), signal.SIGINT)

    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast on a ``host:port`` nobody listens on (``ray.init`` would retry for ever)."""
    host_port = address.removeprefix("ray://")
    host, sep, port = host_port.rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto", "local" or another form Ray resolves itself
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as error:
        raise ValueError(f"no Ray cluster answers at {address}: {error}") from None


# ----------------------------------------------------------------------------------------------
# Tune's experiment: restored only when this user started it here
# ----------------------------------------------------------------------------------------------
def _trust_dir() -> Path:
    """Where the ids of the experiments this user started are recorded (outside any ``out``)."""
    state = os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state"
    return Path(state) / "midair-fatigue" / "sweeps"


def _experiment(out: Path) -> dict | None:
    """``<out>/tune/sweep.json`` (id, configuration, points) and whether it is trusted, or None."""
    try:
        manifest = json.loads((out / "tune" / f"{EXPERIMENT}.json").read_text())
        ident = manifest["id"]
        if not (manifest["format"] == EXPERIMENT_FORMAT and len(ident) == 32 and ident.isalnum()):
            return None
    except (OSError, UnicodeDecodeError, ValueError, TypeError, KeyError, AttributeError):
        return None
    try:
        trusted = (_trust_dir() / ident).read_text() == str(out)
    except (OSError, UnicodeDecodeError):
        trusted = False
    return manifest | {"trusted": trusted}


def _new_experiment(out: Path, config: SweepConfig, todo: list[SweepPoint]) -> None:
    """Delete the experiment in `out` (unread), record a new one's id here and in `out`."""
    old = _experiment(out)
    shutil.rmtree(out / "tune" / EXPERIMENT, ignore_errors=True)
    if old is not None:
        (_trust_dir() / old["id"]).unlink(missing_ok=True)
    ident = secrets.token_hex(16)
    _trust_dir().mkdir(mode=0o700, parents=True, exist_ok=True)
    write_text(_trust_dir() / ident, str(out))
    manifest = {"format": EXPERIMENT_FORMAT, "id": ident, "config": config.fingerprint()}
    manifest["points"] = [p.key for p in todo]
    write_text(out / "tune" / f"{EXPERIMENT}.json", json.dumps(manifest, indent=2) + "\n")


def _tuner(out, config, todo, point_fn, run, *, cpus_per_point, retries, progress):
    """A Tuner for the points `todo`: Tune's interrupted experiment restored, or a new one."""
    from ray import tune

    trainable = tune.with_resources(
        tune.with_parameters(_trial, point_fn=point_fn, config=config, out=str(out), run=run),
        {"cpu": cpus_per_point},
    )
    path = out / "tune" / EXPERIMENT
    manifest = _experiment(out)
    if (
        manifest is not None
        and manifest["trusted"]
        and manifest.get("config") == config.fingerprint()
        and {p.key for p in todo} <= set(manifest.get("points", ()))
        and tune.Tuner.can_restore(path)
    ):
        # Finished trials keep their results; unfinished and failed ones run again.
        return tune.Tuner.restore(str(path), trainable, restart_errored=True)
    _new_experiment(out, config, todo)
    return tune.Tuner(
        trainable,
        param_space={
            "point": tune.grid_search([{"effort": p.effort, "tau_f": p.tau_f} for p in todo])
        },
        # A worker that finished its point takes the next one: no new process, no imports again.
        tune_config=tune.TuneConfig(trial_dirname_creator=_trial_dirname, reuse_actors=True),
        run_config=tune.RunConfig(
            name=EXPERIMENT,
            storage_path=str(out / "tune"),
            failure_config=tune.FailureConfig(max_failures=retries),
            verbose=1 if progress else 0,
        ),
    )


# ----------------------------------------------------------------------------------------------
# The sweep
# ----------------------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What a sweep run did and where its results are.

    Attributes
    ----------
    rows : list of dict
        The rows of ``sweep.csv``: one per finished point of the grid, in grid order.
    trained : list of SweepPoint
        Points finished by this run (in grid order, as all lists here).
    skipped : list of SweepPoint
        Points found finished and not run again: in ``out``'s point records, or finished
        trials of the interrupted experiment this run restored.
    failed : dict
        ``{point: message}`` of the points that failed on every attempt.
    not_started : list of SweepPoint
        Points left for a later run by ``max_points``.
    csv, figure : pathlib.Path or None
        ``sweep.csv`` and ``sweep.png`` (None when no point is finished).
    """

    rows: list[dict[str, Any]]
    trained: list[SweepPoint] = field(default_factory=list)
    skipped: list[SweepPoint] = field(default_factory=list)
    failed: dict[SweepPoint, str] = field(default_factory=dict)
    not_started: list[SweepPoint] = field(default_factory=list)
    csv: Path | None = None
    figure: Path | None = None


def _points(efforts: Iterable[str], taus: Iterable[float]) -> list[SweepPoint]:
    efforts, taus = list(efforts), list(taus)
    if not efforts:
        raise ValueError(f"efforts must name at least one of {', '.join(EFFORTS)}")
    if not taus:
        raise ValueError("tau_f values must not be empty")
    if len(taus) > MAX_TAU_VALUES:
        raise ValueError(f"a sweep takes at most {MAX_TAU_VALUES} tau_f values, got {len(taus)}")
    points = [SweepPoint(e, t) for e in efforts for t in taus]
    keys = [p.key for p in points]
    duplicates = sorted({k for k in keys if keys.count(k) > 1})
    if duplicates:
        raise ValueError(f"the grid repeats points: {', '.join(duplicates)}")
    return points


def _read_point(path: Path) -> dict | None:
    """The finished point saved at `path`; None if there is none (or it is unreadable: rerun).

    Raises
    ------
    ValueError
        If the file is a point record with its configuration or measures missing (a damaged
        or hand-edited file: the message says to delete it).
    """
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not (isinstance(record, dict) and record.get("format") == POINT_FORMAT):
        return None
    for key in ("config", "overall"):
        if not isinstance(record.get(key), dict):
            raise ValueError(
                f"{path} is damaged: it has no {key!r} object; delete it to run the point again"
            )
    missing = [m for m in (*MEASURES, "naturalness") if m not in record["overall"]]
    if missing:
        raise ValueError(
            f"{path} is damaged: it lacks the measures {', '.join(missing)}; delete it to run "
            "the point again"
        )
    return record


def run_sweep(
    tau_f: Sequence[float] = THESIS_TAU_F,
    efforts: Sequence[str] = EFFORTS,
    *,
    out: str | os.PathLike,
    config: SweepConfig | None = None,
    backend: str = "ray",
    address: str | None = None,
    num_cpus: int | None = None,
    cpus_per_point: float = 1.0,
    max_points: int | None = None,
    retries: int = 1,
    progress: bool = True,
    point_fn: PointFunction = run_point,
) -> SweepResult:
    """Train and evaluate every (effort, τ_F) point not yet finished in `out`; write the results.

    Parameters
    ----------
    tau_f : sequence of float
        τ_F values (>= 0), e.g. :func:`tau_grid`'s; default the thesis's :data:`THESIS_TAU_F`.
    efforts : sequence of str
        Effort models, a subset of :data:`EFFORTS`.
    out : path-like
        Output folder: ``points/``, ``runs/``, ``tune/``, ``sweep.csv``, ``sweep.png``.
    config : SweepConfig, optional
        Training and evaluation settings shared by the points (default ``SweepConfig()``).
    backend : {"ray", "local"}
        ``"ray"``: one Ray Tune trial per point, on a local instance or the cluster at
        `address` (an instance already started with ``ray.init`` is used as it is);
        ``"local"``: one point after the other in this process, without Ray.
    address : str, optional
        Address of a running Ray cluster (``"auto"``, ``"ray://host:10001"``, ...). Its nodes
        must be able to import this package and to write into `out` (a shared file system).
    num_cpus : int, optional
        CPUs of a local Ray instance (default: all).
    cpus_per_point : float
        CPUs reserved per point (one training uses one core).
    max_points : int, optional
        Start at most this many points in this run; the rest wait for a later run.
    retries : int
        Attempts after a point's first failure (Tune's ``FailureConfig(max_failures)``).
    progress : bool
        Show progress: Tune's status table, or a line per point (backend ``"local"``).
    point_fn : callable, optional
        ``point_fn(point, config, run_dir) -> record`` run per point (default
        :func:`run_point`); a record needs at least ``overall`` with every measure, and JSON
        values only.

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        On a bad grid, an unknown effort or backend, `out` holding points of another
        configuration, or Ray missing or not starting.
    KeyboardInterrupt
        When Ctrl-C, SIGTERM or SIGHUP stopped the sweep (after the finished points and the
        CSV are written).
    """
    points = _points(efforts, tau_f)
    config = SweepConfig() if config is None else config
    if backend not in ("ray", "local"):
        raise ValueError(f"backend must be 'ray' or 'local', got {backend!r}")
    if max_points is not None and max_points < 1:
        raise ValueError(f"max_points must be >= 1, got {max_points}")
    if retries < 0:
        raise ValueError(f"retries must be >= 0, got {retries}")
    if not cpus_per_point > 0:
        raise ValueError(f"cpus_per_point must be > 0, got {cpus_per_point}")
    out = Path(out).resolve()
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder; name a folder for the sweep")
    # A sweep folder may come from elsewhere: a link inside it would lead the points' writes
    # (and the removal of a stale run or experiment) out of it.
    link = next((p for p in out.rglob("*") if p.is_symlink()), None) if out.is_dir() else None
    if link is not None:
        raise ValueError(
            f"--out {out} holds a symbolic link ({link.relative_to(out)}); a sweep writes only "
            "inside its folder, so links in it are refused"
        )
    fingerprint = config.fingerprint()
    _remove_stale_temporaries(out)

    records: dict[SweepPoint, dict] = {}
    for point in points:
        record = _read_point(out / "points" / f"{point.key}.json")
        if record is None:
            continue
        if record["config"] != fingerprint:
            differences = _difference(record["config"], fingerprint)
            raise ValueError(
                f"{out} holds points of another configuration ({differences}); "
                "use another --out or the same settings"
            )
        records[point] = record
    result = SweepResult(rows=[], skipped=list(records))
    todo = [p for p in points if p not in records]
    if max_points is not None:
        todo, result.not_started = todo[:max_points], todo[max_points:]

    interrupted: list[SweepPoint] = []  # by Ctrl-C, SIGTERM or SIGHUP: Tune stopped its trials
    if todo:
        with _stop_on_signals():
            if backend == "ray":
                with _ray(address, num_cpus):
                    outcomes = _run_tune(
                        out, config, todo, point_fn, cpus_per_point, retries, progress
                    )
            else:
                outcomes = _run_local(config, out, todo, point_fn, retries, progress)
        for point in todo:  # a restored experiment may hold points recorded since
            record, message, earlier = outcomes.get(point, (None, None, False))
            if record is not None:
                records[point] = _save_point(out, point, record, config)
                (result.skipped if earlier else result.trained).append(point)
            elif message is not None:
                result.failed[point] = message
            else:
                interrupted.append(point)

    order = {p: k for k, p in enumerate(points)}  # report in grid order
    for found in (result.trained, result.skipped, result.not_started):
        found.sort(key=order.get)
    result.rows = _rows([records[p] for p in points if p in records])
    if result.rows:
        result.csv = _write_rows(out / "sweep.csv", result.rows)
        result.figure = plot_sweep(result.rows, out / "sweep.png", title=_title(config))
    if interrupted:
        print(
            f"interrupted: {len(records)} finished points are saved in {out}; rerun the same "
            "command to continue",
            file=sys.stderr,
        )
        raise KeyboardInterrupt
    return result


#: What a run says of a point: its record (None if none), its error message (None if none), and
#: whether an earlier run had finished it (a trial of a restored experiment).
Outcome = tuple[dict | None, str | None, bool]


def _run_tune(out, config, todo, point_fn, cpus_per_point, retries, progress) -> dict:
    run = secrets.token_hex(8)
    tuner = _tuner(
        out, config, todo, point_fn, run,
        cpus_per_point=cpus_per_point, retries=retries, progress=progress,
    )  # fmt: skip
    outcomes: dict[SweepPoint, Outcome] = {}
    for trial in tuner.fit():
        point = SweepPoint(**trial.config["point"])
        metrics = trial.metrics or {}
        if trial.error is not None:
            log = Path(trial.path) / "error.txt"
            outcomes[point] = (None, f"{_error_text(trial.error)} (log: {log})", False)
        elif "record" in metrics:
            record = json.loads(metrics["record"])
            outcomes[point] = (record, None, metrics.get("run") != run)
        else:  # stopped by an interruption before it finished
            outcomes[point] = (None, None, False)
    return outcomes


def _run_local(config, out, todo, point_fn, retries, progress) -> dict:
    """The points one after the other in this process, each tried ``1 + retries`` times."""
    outcomes: dict[SweepPoint, Outcome] = {}
    for point in todo:
        for attempt in range(1, retries + 2):
            try:
                record = _checked_record(point_fn(point, config, str(out / "runs" / point.key)))
                outcomes[point] = (json.loads(json.dumps(record)), None, False)
                break
            except Exception as error:  # a point's failure; the others go on
                outcomes[point] = (None, _error_text(error), False)
                if progress:
                    print(
                        f"failed {point} (attempt {attempt}): {_error_text(error)}", file=sys.stderr
                    )
        if progress and outcomes[point][0] is not None:
            print(f"done {point}: {_summary_text(outcomes[point][0])}", file=sys.stderr)
    return outcomes


def _remove_stale_temporaries(out: Path) -> None:
    """Delete what a driver killed inside a write left: temporaries of the sweep's own files.

    Run folders clean theirs when their training starts (both with
    :func:`rl.train.remove_stale_temporaries`).
    """
    from rl.train import remove_stale_temporaries

    remove_stale_temporaries(out, ("sweep.csv", "sweep.png"))
    remove_stale_temporaries(out / "points", ("*.json",))
    remove_stale_temporaries(out / "tune", (f"{EXPERIMENT}.json",))


def _save_point(out: Path, point: SweepPoint, record: dict, config: SweepConfig) -> dict:
    """Write the point's record as ``<out>/points/<key>.json``, atomically."""
    record = _checked_record(dict(record)) | {
        "format": POINT_FORMAT,
        "effort": point.effort,
        "tau_f": point.tau_f,
        "config": config.fingerprint(),
        "saved": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_text(out / "points" / f"{point.key}.json", json.dumps(record, indent=2) + "\n")
    return record


def _difference(saved: dict, given: dict, prefix: str = "") -> str:
    diffs = []
    for key in sorted(set(saved) | set(given)):
        a, b = saved.get(key), given.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            inner = _difference(a, b, f"{prefix}{key}.")
            diffs += [inner] if inner else []
        elif a != b:
            diffs.append(f"{prefix}{key}: saved {a!r}, given {b!r}")
    return "; ".join(diffs)


def _error_text(error: BaseException) -> str:
    cause = getattr(error, "cause", None)  # RayTaskError carries the point's own exception
    error = cause if isinstance(cause, BaseException) else error
    # Ray's own errors (a crashed worker, ...) append a traceback: Tune's error.txt has it.
    text = " ".join(str(error).split(" traceback: ")[0].split()) or "no message"
    return f"{type(error).__name__}: {text}"[:500]


def _summary_text(record: dict) -> str:
    o = record["overall"]
    return (
        f"eta {o['naturalness']:.2f}, distance {o['distance']:.3f} m, "
        f"time {o['time_to_reach']:.2f} s, hit rate {o['hit_rate']:.2f} "
        f"(train {record.get('train_s', math.nan):.0f} s)"
    )


def _title(config: SweepConfig) -> str:
    s = config.settings
    steps = f"{s.total_steps:,}"
    if config.second_stage is not None:
        steps += f" + {config.second_stage['total_steps']:,} (second stage)"
    return (
        f"{steps} training steps per point, seed {s.seed}; "
        f"{4 * config.per_zone} evaluation agents ({config.group})"
    )


# ----------------------------------------------------------------------------------------------
# Results: rows, Pareto fronts, CSV and figure
# ----------------------------------------------------------------------------------------------
def pareto_front(naturalness: Sequence[float], cost: Sequence[float]) -> np.ndarray:
    """Mask of the points that no other point dominates (higher η is better, lower cost).

    Point *j* dominates *i* when ``η_j >= η_i`` and ``cost_j <= cost_i`` with at least one
    inequality strict. Points with a NaN neither dominate nor belong to the front.

    Parameters
    ----------
    naturalness, cost : array_like, shape (n,)
        η and the accuracy cost (distance, m, or time to reach, s).

    Returns
    -------
    ndarray of bool, shape (n,)

    Examples
    --------
    >>> pareto_front([3.0, 3.5, 3.2, 3.9], [0.1, 0.2, 0.3, 0.2]).tolist()
    [True, False, False, True]
    """
    eta = np.asarray(naturalness, dtype=float)
    cost = np.asarray(cost, dtype=float)
    if eta.shape != cost.shape or eta.ndim != 1:
        raise ValueError(
            f"naturalness and cost must be 1-D of the same length, got {eta.shape} and {cost.shape}"
        )
    ok = np.isfinite(eta) & np.isfinite(cost)
    e, c = eta[ok][:, None], cost[ok][:, None]
    # dominated[i, j]: point j dominates point i.
    dominated = (e.T >= e) & (c.T <= c) & ((e.T > e) | (c.T < c))
    front = np.zeros(eta.shape, dtype=bool)
    front[ok] = ~dominated.any(axis=1)
    return front


def _rows(records: list[dict]) -> list[dict[str, Any]]:
    # The thesis's v_A is relative to the largest resting segment speed over every point and
    # agent of the sweep (eq. 5.6), so each point's own normalisation is redone here. Points
    # saved before the thesis's definitions (no rest_speed) keep their stored values.
    if records and all("rest_speed_max" in r["overall"] for r in records):
        v_max = max(float(r["overall"]["rest_speed_max"]) for r in records)
        records = [_renormalised(r, v_max) for r in records]
    rows = []
    for r in records:
        o = r["overall"]
        rows.append(
            {
                "effort": r["effort"],
                "tau_f": float(r["tau_f"]),
                "naturalness": float(o["naturalness"]),
                **{m: float(o[m]) for m in MEASURES},
                "rest_speed": float(o.get("rest_speed", math.nan)),
                "v_max": float(o.get("v_max", math.nan)),
                "n_agents": int(o.get("n_agents", 0)),
                "total_steps": int(r.get("total_steps", 0)),
                "train_s": float(r.get("train_s", math.nan)),
                "eval_s": float(r.get("eval_s", math.nan)),
            }
        )
    for effort in EFFORTS:
        mine = [row for row in rows if row["effort"] == effort]
        eta = [row["naturalness"] for row in mine]
        for measure in ("distance", "time_to_reach"):
            front = pareto_front(eta, [row[measure] for row in mine])
            for row, on in zip(mine, front, strict=True):
                row[f"pareto_{measure}"] = bool(on)
    return rows


def _renormalised(record: dict, v_max: float) -> dict:
    """`record` with its overall ``v_A`` and η recomputed for the sweep's ``v_max``."""
    o = dict(record["overall"])
    o["v_max"] = v_max
    o["v_A"] = float(normalised_speed(o["rest_speed"], v_max))
    o["naturalness"] = 4.0 - sum(o[term] for term in NATURALNESS_TERMS)
    return {**record, "overall": o}


def _write_rows(path: Path, rows: list[dict[str, Any]]) -> Path:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        # repr of a float round-trips exactly: the CSV holds the very numbers of the points.
        writer.writerows(
            [{k: repr(v) if isinstance(v, float) else v for k, v in row.items()} for row in rows]
        )
    return path


def read_sweep_csv(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of a ``sweep.csv`` with numbers as numbers and the Pareto flags as bools.

    Raises
    ------
    ValueError
        If the file is not a sweep CSV (a column is missing or a value malformed).
    """
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        required = {"effort", "tau_f", "naturalness", "distance", "time_to_reach"}
        missing = required - set(reader.fieldnames or ())
        if missing:
            raise ValueError(f"{path} is not a sweep CSV: no column {', '.join(sorted(missing))}")
        rows = []
        for line, raw in enumerate(reader, start=2):
            try:
                row: dict[str, Any] = {}
                for key, value in raw.items():
                    if key == "effort":
                        row[key] = value
                    elif key.startswith("pareto_"):
                        if value not in ("True", "False"):
                            raise ValueError(f"{key} must be True or False")
                        row[key] = value == "True"
                    elif key in ("n_agents", "total_steps"):
                        row[key] = int(value)
                    else:
                        row[key] = float(value)
            except (TypeError, ValueError) as error:
                raise ValueError(f"{path} line {line}: {error}") from None
            rows.append(row)
    return rows


def plot_sweep(
    rows: Sequence[dict[str, Any]], path: str | os.PathLike | None = None, *, title: str = ""
):
    """The Fig. 5.3-style figure: median distance and time to reach against naturalness η.

    One colour per effort model, each point labelled with its τ_F; the Pareto front of each
    model in each panel (:func:`pareto_front`) is drawn filled and joined by a line, dominated
    points hollow.

    Parameters
    ----------
    rows : sequence of dict
        Rows of ``sweep.csv`` (:func:`read_sweep_csv`) with ``effort``, ``tau_f``,
        ``naturalness``, ``distance`` and ``time_to_reach``.
    path : path-like, optional
        Save the figure there (atomically) and return the path; else return the figure.
    title : str
        Second line of the figure title.

    Returns
    -------
    pathlib.Path or matplotlib.figure.Figure
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("distance", "median distance to target (m)"),
        ("time_to_reach", "median time to reach (s)"),
    )
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), layout="constrained")
    styles = {"3cc-r": ("C0", "o", "3CC-r"), "instantaneous": ("C3", "s", "instantaneous")}
    for ax, (measure, label) in zip(axes, panels, strict=True):
        for effort in EFFORTS:
            mine = [r for r in rows if r["effort"] == effort]
            if not mine:
                continue
            color, marker, name = styles[effort]
            eta = np.array([r["naturalness"] for r in mine])
            cost = np.array([r[measure] for r in mine])
            front = pareto_front(eta, cost)
            ax.scatter(
                eta[~front],
                cost[~front],
                marker=marker,
                facecolors="none",
                edgecolors=color,
                s=36,
                label=f"{name}",
            )
            order = np.argsort(eta[front])
            ax.plot(eta[front][order], cost[front][order], "-", color=color, lw=1.2, alpha=0.7)
            ax.scatter(
                eta[front],
                cost[front],
                marker=marker,
                color=color,
                s=46,
                edgecolors="k",
                linewidths=0.6,
                label=f"{name}: Pareto front",
                zorder=3,
            )
            for r, x, y in zip(mine, eta, cost, strict=True):
                if np.isfinite(x) and np.isfinite(y):
                    ax.annotate(
                        f"{r['tau_f']:g}",
                        (x, y),
                        textcoords="offset points",
                        xytext=(4, 3),
                        fontsize=7,
                        color=color,
                    )
        ax.set_xlabel("naturalness η (4: fully natural)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, title="effort model (labels: τ_F)", title_fontsize=8)
    fig.suptitle("Naturalness vs accuracy over τ_F" + (f"\n{title}" if title else ""), fontsize=11)
    if path is None:
        return fig
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)


# ----------------------------------------------------------------------------------------------
# Command line: python -m validation sweep
# ----------------------------------------------------------------------------------------------
def add_parser(commands: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to the subparsers of ``python -m validation``."""
    p = commands.add_parser(
        "sweep",
        help="retrain per tau_F and effort model; naturalness vs accuracy (Fig. 5.3)",
        description=(
            "Train and evaluate one PPO agent per (effort model, tau_F), one Ray Tune trial "
            "each; finished points are kept in --out and a rerun continues where the last one "
            "stopped. Writes sweep.csv and sweep.png into --out. Exit status 1 if some point "
            "failed on every attempt. The files in --out are read as data: point records as "
            "JSON, checkpoints with weights only (never pickled code); Tune's pickled state is "
            "restored only where this user started it, so a sweep folder from elsewhere is "
            "safe to continue; every write stays inside --out. A local Ray instance listens "
            "on 127.0.0.1 only; kill (SIGTERM) or hang-up stop it as Ctrl-C does."
        ),
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("results/sweep"),
        help="output folder (default: %(default)s)",
    )
    grid = p.add_mutually_exclusive_group()
    grid.add_argument(
        "--tau-grid",
        type=float,
        nargs=3,
        metavar=("START", "STOP", "STEP"),
        help=f"tau_F from START to STOP in steps of STEP, at most {MAX_TAU_VALUES} values "
        "(default: 0 0.5 0.02)",
    )
    grid.add_argument("--tau-f", type=float, nargs="+", metavar="TAU", help="tau_F values")
    p.add_argument(
        "--effort",
        nargs="+",
        default=list(EFFORTS),
        metavar="EFFORT",
        help=f"effort models (default: {' '.join(EFFORTS)})",
    )
    train = p.add_argument_group("training (rl.PPOSettings)")
    train.add_argument("--preset", default="default", help="PPO preset: default or thesis")
    train.add_argument("--total-steps", type=int, help="environment steps per training")
    train.add_argument("--seed", type=int, help="training seed (the same for every point)")
    train.add_argument(
        "--settings",
        type=json_object,
        metavar="JSON",
        help="other PPOSettings fields, e.g. '{\"num_envs\": 8}'",
    )
    train.add_argument(
        "--checkpoint-every",
        type=int,
        help="also checkpoint every N updates (default: rl.train's time-based checkpoints)",
    )
    train.add_argument(
        "--second-stage",
        type=json_object,
        metavar="JSON",
        help="then a second training from each point's policy, e.g. '{\"env_kwargs\": "
        '{"change_cost": 7200}, "total_steps": 3000000}\'; the point is its agent',
    )
    ev = p.add_argument_group("evaluation")
    ev.add_argument("--per-zone", type=int, default=5, help="agents per zone (default 5)")
    ev.add_argument("--eval-seed", type=int, default=2020, help="seed of the agents")
    ev.add_argument("--group", choices=("G1", "G2"), default="G1", help="rest group")
    run = p.add_argument_group("execution")
    run.add_argument(
        "--backend",
        choices=("ray", "local"),
        default="ray",
        help="ray (default): Ray Tune; local: one point after the other, no Ray",
    )
    run.add_argument(
        "--address",
        help="Ray cluster address (default: start a local instance, on 127.0.0.1 only)",
    )
    run.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance (default: all)")
    run.add_argument("--max-points", type=int, help="start at most this many points now")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_main)
    return p


def _main(args: argparse.Namespace) -> int:
    from rl import PPOSettings

    check_output_folder(args.out)
    try:
        taus = tau_grid(*args.tau_grid) if args.tau_grid else (args.tau_f or THESIS_TAU_F)
        overrides = dict(args.settings or {})
        if args.total_steps is not None:
            overrides["total_steps"] = args.total_steps
        if args.seed is not None:
            overrides["seed"] = args.seed
        try:
            settings = PPOSettings.preset(args.preset, **overrides)
        except TypeError as error:  # an unknown field name
            raise ValueError(f"--settings: {error}") from None
        config = SweepConfig(
            settings,
            per_zone=args.per_zone,
            eval_seed=args.eval_seed,
            group=args.group,
            checkpoint_every=args.checkpoint_every,
            second_stage=args.second_stage,
        )
        if args.num_cpus is not None and args.num_cpus < 1:
            raise ValueError(f"--num-cpus must be >= 1, got {args.num_cpus}")
        if args.address is not None and args.backend != "ray":
            raise ValueError("--address needs --backend ray")
        result = run_sweep(
            taus,
            args.effort,
            out=args.out,
            config=config,
            backend=args.backend,
            address=args.address,
            num_cpus=args.num_cpus,
            max_points=args.max_points,
            progress=not args.quiet,
        )
    except ValueError as error:
        raise UsageError(" ".join(str(error).split())) from None
    print(
        f"{len(result.trained)} points trained, {len(result.skipped)} already done, "
        f"{len(result.failed)} failed, {len(result.not_started)} left for a later run"
    )
    if result.csv is not None:
        print(f"wrote {result.csv}\nwrote {result.figure}")
    for point, message in result.failed.items():
        print(f"failed: {point}: {message}", file=sys.stderr)
    if result.failed:
        print("rerun the same command to retry the failed points", file=sys.stderr)
        return 1
    return 0
