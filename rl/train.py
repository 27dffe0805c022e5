"""Train a PPO agent from the command line: ``python -m rl.train [options]``.

Every field of :class:`rl.ppo.PPOSettings` is an option (``--num-envs 32``, ``--no-anneal-lr``,
``--env-kwargs '{"tau_f": 0.1}'``, ``--target-kl none``); ``--preset thesis`` starts from the
thesis's settings instead of the defaults. ``python -m rl.train --help`` lists them all.

A run writes into its folder (``--run-dir``, by default ``runs/<env>-seed<seed>-<time>``):

``settings.json``
    The full settings.
``run.json``
    Git revision (and whether the tree had uncommitted changes), seed, command line, library
    versions, start time, the times of any resumes and, for a warm start (``--init-policy``),
    the policy file's path and SHA-256.
``metrics.csv``
    One row per update: steps, wall time, episode return and length, reward per step, approximate
    KL, clip fraction, explained variance, entropy, losses, action std, learning rate, the logged
    info means and steps per second.
``checkpoint.pt``
    Everything needed to continue exactly (network, optimiser, random streams, the
    environments' state), as tensors and plain values only (:mod:`rl.snapshot`).
``policy.pt``
    The trained policy for :func:`rl.load_policy` (weights and normalisation statistics),
    written at the end.
``learning_curve.png``
    Return, task measures and PPO diagnostics against environment steps.

Checkpoint, ``metrics.csv`` and ``learning_curve.png`` are rewritten atomically every
``--checkpoint-seconds`` (30 by default) or ``--checkpoint-every`` updates, and at the end.

``--resume RUN_DIR`` continues an interrupted (or ``--max-updates``-limited) run from its last
checkpoint; with the same settings it produces the same numbers, bit for bit, as an
uninterrupted run. Bad input (an unknown option, an invalid value, an unreadable checkpoint,
settings that differ from the run being resumed) prints one line on stderr and exits with
status 2.

A run folder from elsewhere is data: ``--resume`` reads ``checkpoint.pt`` with
``torch.load(..., weights_only=True)`` (tensors and plain values; a file holding any other
pickled object is refused, not loaded) and rebuilds the environments from the saved settings,
then writes the saved arrays into them. Nothing in the folder is run as code. A start or a
resume also deletes the temporary files (``.checkpoint.pt.<random>.tmp``, ...) that a process
killed inside a write left behind; a run folder is for one training at a time.
"""

from __future__ import annotations

import argparse
import ast
import csv
import dataclasses
import datetime as _dt
import hashlib
import inspect
import io
import itertools
import json
import math
import os
import platform
import subprocess
import sys
import textwrap
import time
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from rl import snapshot
from rl.policy import CHECKPOINT_FORMAT, _policy_payload, load_torch_data, save_torch
from rl.ppo import PPO, PRESETS, PPOSettings, _Carry, make_envs
from threecc.command_line import ArgumentParser, json_object
from threecc.files import temporary_name_pattern, write_bytes

__all__ = [
    "field_docs",
    "from_state_dict",
    "main",
    "remove_stale_temporaries",
    "resume",
    "state_dict",
    "train",
]

#: Metrics that measure time and so differ between otherwise identical runs.
TIMING_COLUMNS = ("time_s", "steps_per_s")


class _BadInput(ValueError):
    """Input the user can fix; reported on one line with exit status 2."""


# ----------------------------------------------------------------------------------------------
# Run folder
# ----------------------------------------------------------------------------------------------
#: Files of a run folder written atomically (their temporaries are cleaned at each start).
RUN_FILES = (
    "settings.json",
    "run.json",
    "metrics.csv",
    "checkpoint.pt",
    "policy.pt",
    "learning_curve.png",
)


def remove_stale_temporaries(
    run_dir: str | os.PathLike[str], names: Sequence[str] = RUN_FILES
) -> list[Path]:
    """Delete the temporary files a process killed inside a write left in a run folder.

    Only temporaries of the run's own files (``.checkpoint.pt.<random>.tmp``, ...; see
    :func:`threecc.files.temporary_name_pattern`) are removed. A run folder is used by one
    training at a time, so none of them can belong to a write still in progress. `names`
    (file names or glob patterns such as ``"*.json"``) replaces the run's files for another
    folder written the same way (a sweep's).

    Returns
    -------
    list of pathlib.Path
        The files removed.
    """
    run_dir = Path(run_dir)
    removed = []
    for name in names:
        for stale in run_dir.glob(temporary_name_pattern(name)):
            if stale.is_file() and not stale.is_symlink():
                stale.unlink(missing_ok=True)
                removed.append(stale)
    return removed


def _write_json(path: Path, obj: Any) -> None:
    write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def _write_csv(path: Path, rows: list[dict[str, float]]) -> None:
    out = io.StringIO()
    if rows:
        columns = list(rows[0])
        for row in rows[1:]:
            columns += [k for k in row if k not in columns]
        writer = csv.DictWriter(out, columns, restval="nan", lineterminator="\n")
        writer.writeheader()
        writer.writerows([{k: _fmt(v) for k, v in row.items()} for row in rows])
    write_bytes(path, out.getvalue().encode())


def _fmt(value: Any) -> str:
    # repr of a float round-trips exactly, so the CSV holds the very numbers of the run.
    return repr(float(value)) if isinstance(value, float) else str(value)


def read_metrics(path: str | os.PathLike[str]) -> list[dict[str, float]]:
    """Rows of a run's ``metrics.csv`` as dictionaries of floats."""
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _git_revision() -> tuple[str | None, bool | None]:
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10
        )
        if rev.returncode != 0:
            return None, None
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return rev.stdout.strip(), bool(status.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return None, None


def _now() -> str:
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


def _run_info(settings: PPOSettings, command: Sequence[str] | None) -> dict[str, Any]:
    revision, dirty = _git_revision()
    init = None
    if settings.init_policy is not None:
        digest = hashlib.sha256(Path(settings.init_policy).read_bytes()).hexdigest()
        init = {"path": settings.init_policy, "sha256": digest}
    return {
        "git_revision": revision,
        "git_dirty": dirty,
        "seed": settings.seed,
        "command": list(command) if command is not None else None,
        "started": _now(),
        "resumed": [],
        "init_policy": init,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "gymnasium": gym.__version__,
        "platform": platform.platform(),
    }


def default_run_dir(settings: PPOSettings) -> Path:
    """``runs/<env id with / replaced>-seed<seed>-<YYYYmmdd-HHMMSS>``."""
    name = settings.env_id.split(":")[-1].replace("/", "_")
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{name}-seed{settings.seed}-{stamp}"


# ----------------------------------------------------------------------------------------------
# Checkpoints: the whole state of a run, as data
# ----------------------------------------------------------------------------------------------
#: The parts of :func:`state_dict` that :func:`from_state_dict` reads.
_STATE_KEYS = ("settings", "policy", "optimizer", "return_rms", "generator", "rng")
_STATE_KEYS += ("update_index", "global_step", "carry", "envs")


def state_dict(agent: PPO) -> dict[str, Any]:
    """Everything `agent` needs to continue exactly, as tensors and plain values (no pickled code).

    Network, optimiser, random streams, counters, the rollout carry and the environments'
    state (:func:`rl.snapshot.capture`): ``torch.load(..., weights_only=True)`` reads it.

    Raises
    ------
    ValueError
        If the environments hold state that :mod:`rl.snapshot` cannot save as data (the
        message names the attribute).
    """
    try:
        envs = snapshot.capture(agent.envs)
    except ValueError as error:
        raise ValueError(f"the run cannot be checkpointed: envs: {error}") from None
    carry = None if agent.carry is None else snapshot.capture(dataclasses.asdict(agent.carry))
    return {
        "format": CHECKPOINT_FORMAT,
        "settings": agent.settings.to_dict(),
        "policy": _policy_payload(agent.network),
        "optimizer": agent.optimizer.state_dict(),
        "return_rms": agent.return_rms.state_dict(),
        "generator": agent.generator.get_state(),
        "rng": agent.rng.bit_generator.state,
        "update_index": agent.update_index,
        "global_step": agent.global_step,
        "carry": carry,
        "envs": envs,
    }


def from_state_dict(state: dict[str, Any], envs: Any = None) -> PPO:
    """Rebuild a :class:`~rl.PPO` run from :func:`state_dict`, environments included.

    Parameters
    ----------
    state : dict
        A :func:`state_dict` (as read from a checkpoint file: checked, not trusted).
    envs : gymnasium.vector.VectorEnv, optional
        Fresh environments built like the saved ones, to receive their state; by default
        :func:`rl.ppo.make_envs` of the saved settings (what :class:`~rl.PPO` does with
        ``envs=None``).

    Raises
    ------
    ValueError
        If ``state`` is not a PPO checkpoint, lacks a part, or does not fit the environments.
    """
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"not a PPO checkpoint (expected format {CHECKPOINT_FORMAT!r})")
    missing = [k for k in _STATE_KEYS if k not in state]
    if missing:
        raise ValueError(f"the PPO checkpoint lacks {', '.join(missing)}")
    if not isinstance(state["settings"], dict):
        raise ValueError("the PPO checkpoint's settings are not a dict of settings")
    try:
        settings = PPOSettings(**state["settings"])
    except TypeError as error:  # an unknown or missing field name
        raise ValueError(f"the PPO checkpoint's settings: {error}") from None
    fresh = envs if envs is not None else make_envs(settings)
    try:
        # The saved network replaces a warm start: its policy file is not needed to resume.
        start = dataclasses.replace(settings, init_policy=None)
        agent = PPO(snapshot.restore(state["envs"], fresh), start)
        agent.settings = settings
        agent.network.load_state_dict(state["policy"]["state_dict"])
        agent.optimizer.load_state_dict(state["optimizer"])
        agent.return_rms.load_state_dict(state["return_rms"])
        agent.generator.set_state(state["generator"])
        agent.rng.bit_generator.state = state["rng"]
        agent.update_index = int(state["update_index"])
        agent.global_step = int(state["global_step"])
        carry = state["carry"]
        agent.carry = None if carry is None else _Carry(**snapshot.restore(carry))
    except (KeyError, TypeError, RuntimeError, AttributeError) as error:
        # load_state_dict raises RuntimeError on mismatched tensors.
        message = " ".join(str(error).split())
        raise ValueError(f"malformed PPO checkpoint: {type(error).__name__}: {message}") from None
    return agent


# ----------------------------------------------------------------------------------------------
# Training
# ----------------------------------------------------------------------------------------------
def train(
    settings: PPOSettings,
    run_dir: str | os.PathLike[str],
    *,
    max_updates: int | None = None,
    checkpoint_every: int | None = None,
    checkpoint_seconds: float = 30.0,
    progress: bool = True,
    command: Sequence[str] | None = None,
) -> Path:
    """Train a new run in ``run_dir`` (created; it must not hold a run already).

    Parameters
    ----------
    settings : PPOSettings
    run_dir : path-like
        Folder of the run.
    max_updates : int, optional
        Stop after this many updates (continue later with :func:`resume`).
    checkpoint_every : int, optional
        Write the checkpoint (and ``metrics.csv`` and the learning curve) after every this many
        updates.
    checkpoint_seconds : float
        ... and whenever this many seconds have passed since the last one; always at the end.
        (A checkpoint stores the environments' state as arrays: 128 pointing arms take
        about 4.5 MB.)
    progress : bool
        Show a tqdm progress bar on stderr.
    command : sequence of str, optional
        Command line recorded in ``run.json``.

    Returns
    -------
    pathlib.Path
        The run folder.

    Raises
    ------
    ValueError
        If the folder already holds a run or an argument is invalid.
    """
    run_dir = Path(run_dir)
    _check_loop_args(max_updates, checkpoint_every, checkpoint_seconds)
    if (run_dir / "checkpoint.pt").exists() or (run_dir / "settings.json").exists():
        raise _BadInput(f"{run_dir} already holds a run; continue it with --resume {run_dir}")
    try:
        agent = PPO(None, settings)
    except (TypeError, ImportError) as error:
        # Wrong env_kwargs or an unimportable "module:Id" are input errors, not bugs.
        raise _BadInput(
            f"cannot create {settings.env_id!r} with env_kwargs {settings.env_kwargs}: {error}"
        ) from None
    run_dir.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(run_dir)
    _write_json(run_dir / "settings.json", settings.to_dict())
    _write_json(run_dir / "run.json", _run_info(settings, command))
    _loop(agent, run_dir, [], 0.0, max_updates, checkpoint_every, checkpoint_seconds, progress)
    return run_dir


def resume(
    run_dir: str | os.PathLike[str],
    *,
    settings: PPOSettings | None = None,
    max_updates: int | None = None,
    checkpoint_every: int | None = None,
    checkpoint_seconds: float = 30.0,
    progress: bool = True,
) -> Path:
    """Continue the run in ``run_dir`` exactly where its last checkpoint left it.

    Parameters
    ----------
    run_dir : path-like
        Folder of a run started by :func:`train`.
    settings : PPOSettings, optional
        If given, must equal the run's settings (a guard against resuming the wrong run).
    max_updates, checkpoint_every, checkpoint_seconds, progress
        As for :func:`train`.

    Returns
    -------
    pathlib.Path
        The run folder.

    Raises
    ------
    ValueError
        If the folder holds no readable checkpoint or ``settings`` differ from the run's.
    """
    run_dir = Path(run_dir)
    _check_loop_args(max_updates, checkpoint_every, checkpoint_seconds)
    state = _load_checkpoint(run_dir / "checkpoint.pt")
    saved = PPOSettings(**state["settings"])
    if settings is not None and settings != saved:
        raise _BadInput(_difference(saved, settings, run_dir))
    try:
        agent = from_state_dict(state)
    except (TypeError, ImportError, gym.error.Error) as error:
        raise _BadInput(f"cannot rebuild the environments of {run_dir}: {error}") from None
    remove_stale_temporaries(run_dir)
    info_path = run_dir / "run.json"
    info = json.loads(info_path.read_text()) if info_path.exists() else {}
    if not isinstance(info, dict):
        raise _BadInput(f"{info_path} is damaged: it holds no JSON object of run information")
    info.setdefault("resumed", []).append(_now())
    _write_json(info_path, info)
    _loop(
        agent,
        run_dir,
        state["metrics"],
        state["elapsed_s"],
        max_updates,
        checkpoint_every,
        checkpoint_seconds,
        progress,
    )
    return run_dir


def _check_loop_args(
    max_updates: int | None, checkpoint_every: int | None, checkpoint_seconds: float
) -> None:
    if max_updates is not None and max_updates < 1:
        raise _BadInput(f"max_updates must be at least 1, got {max_updates}")
    if checkpoint_every is not None and checkpoint_every < 1:
        raise _BadInput(f"checkpoint_every must be at least 1 or none, got {checkpoint_every}")
    if not checkpoint_seconds >= 0:
        raise _BadInput(f"checkpoint_seconds must be at least 0, got {checkpoint_seconds}")


def _load_checkpoint(path: Path) -> dict[str, Any]:
    """The checkpoint at `path`, read as data (never pickled code), its run entries checked."""
    if not path.is_file():
        raise _BadInput(f"no checkpoint at {path}")
    try:
        state = load_torch_data(path, "checkpoint")
    except ValueError as error:
        raise _BadInput(str(error)) from None
    if not isinstance(state, dict) or "metrics" not in state or "elapsed_s" not in state:
        raise _BadInput(f"{path} is not a training checkpoint of rl.train")
    settings = state.get("settings")
    if not isinstance(settings, dict):
        raise _BadInput(f"{path} is damaged: it holds no settings (a dict of PPOSettings fields)")
    try:
        PPOSettings(**settings)
    except (TypeError, ValueError) as error:
        raise _BadInput(f"{path} is damaged: its settings are invalid: {error}") from None
    metrics, elapsed = state["metrics"], state["elapsed_s"]
    if not (isinstance(metrics, list) and all(isinstance(row, dict) for row in metrics)):
        raise _BadInput(f"{path} is damaged: its metrics are not a list of rows")
    if isinstance(elapsed, bool) or not isinstance(elapsed, int | float):
        raise _BadInput(f"{path} is damaged: elapsed_s is not a number")
    return state


def _difference(saved: PPOSettings, given: PPOSettings, run_dir: Path) -> str:
    diffs = [
        f"{f.name} (run: {getattr(saved, f.name)!r}, given: {getattr(given, f.name)!r})"
        for f in dataclasses.fields(PPOSettings)
        if getattr(saved, f.name) != getattr(given, f.name)
    ]
    return f"settings differ from the run in {run_dir}: " + "; ".join(diffs)


def _loop(
    agent: PPO,
    run_dir: Path,
    history: list[dict[str, float]],
    elapsed: float,
    max_updates: int | None,
    checkpoint_every: int | None,
    checkpoint_seconds: float,
    progress: bool,
) -> None:
    from rl.progress import progress_bar, tensorboard_log

    settings = agent.settings
    # The checkpoint is authoritative: rows written after it (by an interrupted run) are dropped.
    history = list(history[: agent.update_index])
    _write_csv(run_dir / "metrics.csv", history)
    bar = progress_bar(
        total=settings.num_updates * settings.batch_size,
        initial=agent.global_step,
        unit="step",
        unit_scale=True,
        disable=not progress,
        dynamic_ncols=True,
        desc=run_dir.name,
    )
    board = tensorboard_log(run_dir, agent.global_step)  # a no-op without tensorboard
    start = last_save = time.perf_counter()
    done_here = since_save = 0
    try:
        while not agent.done:
            metrics = agent.iterate()
            metrics = {"update": metrics.pop("update"), "steps": metrics.pop("steps")} | {
                "time_s": elapsed + time.perf_counter() - start,
                **metrics,
            }
            history.append(metrics)
            board.write(metrics)
            done_here += 1
            since_save += 1
            tic = time.perf_counter()
            final = agent.done or (max_updates is not None and done_here >= max_updates)
            if (
                final
                or (checkpoint_every is not None and since_save >= checkpoint_every)
                or tic - last_save >= checkpoint_seconds
            ):
                _save_checkpoint(agent, run_dir, history, elapsed + tic - start)
                _write_csv(run_dir / "metrics.csv", history)
                plot_learning_curve(history, run_dir / "learning_curve.png", title=_title(settings))
                last_save = time.perf_counter()
                since_save = 0
            bar.update(settings.batch_size)
            bar.set_postfix(_postfix(metrics), refresh=False)
            if final:
                break
    except KeyboardInterrupt:
        bar.close()
        print(
            f"interrupted; continue from update {_checkpointed(run_dir)} with: "
            f"python -m rl.train --resume {run_dir}",
            file=sys.stderr,
        )
        _write_csv(run_dir / "metrics.csv", history)
        plot_learning_curve(history, run_dir / "learning_curve.png", title=_title(settings))
        raise
    bar.close()
    board.close()
    if agent.done:
        agent.policy().save(run_dir / "policy.pt")
    else:
        print(
            f"stopped after update {agent.update_index} of {agent.num_updates}; continue with: "
            f"python -m rl.train --resume {run_dir}",
            file=sys.stderr,
        )


def _save_checkpoint(
    agent: PPO, run_dir: Path, history: list[dict[str, float]], elapsed: float
) -> None:
    state = state_dict(agent)
    state["metrics"] = history
    state["elapsed_s"] = elapsed
    save_torch(state, run_dir / "checkpoint.pt")


def _checkpointed(run_dir: Path) -> int | str:
    try:
        return int(_load_checkpoint(run_dir / "checkpoint.pt")["update_index"])
    except (ValueError, KeyError, TypeError):
        return "the start (no checkpoint yet)"


def _postfix(metrics: dict[str, float]) -> dict[str, str]:
    out = {"R": f"{metrics['return_mean']:.3g}", "r": f"{metrics['reward_mean']:.3g}"}
    if not math.isnan(metrics.get("info_distance", math.nan)):
        out["d"] = f"{metrics['info_distance']:.3f}"
    out["kl"] = f"{metrics['approx_kl']:.3f}"
    out["ev"] = f"{metrics['explained_variance']:.2f}"
    return out


def _title(settings: PPOSettings) -> str:
    kwargs = ", ".join(f"{k}={v!r}" for k, v in settings.env_kwargs.items())
    # Wrapped: a generalist's options run to 300 characters, wider than the figure.
    return textwrap.fill(f"{settings.env_id}({kwargs}), seed {settings.seed}", 140)


# ----------------------------------------------------------------------------------------------
# Learning curve
# ----------------------------------------------------------------------------------------------
def plot_learning_curve(
    metrics: list[dict[str, float]], path: str | os.PathLike[str], *, title: str = ""
) -> None:
    """Plot the rows of a run's metrics against environment steps into a PNG (atomically).

    Panels: episode return and reward per step; the task measures (``info_distance`` and
    ``info_hit``, if logged; else episode length); approximate KL and clip fraction; explained
    variance; entropy and action standard deviation; steps per second.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def col(key: str) -> np.ndarray:
        return np.array([m.get(key, math.nan) for m in metrics], dtype=float)

    task = not np.all(np.isnan(col("info_distance")))
    # Per panel: title, the left axis's (metric, label), the right axis's or None.
    panels = [
        ("return", ("return_mean", "episode return"), ("reward_mean", "reward per step")),
        ("task", ("info_distance", "distance to target (m)"), ("info_hit", "hit fraction"))
        if task
        else ("episode length", ("length_mean", "episode length (steps)"), None),
        (
            "policy change per update",
            ("approx_kl", "approximate KL"),
            ("clip_fraction", "clip fraction"),
        ),
        ("value fit", ("explained_variance", "explained variance"), None),
        ("exploration", ("entropy", "entropy (nats)"), ("action_std", "mean action std")),
        ("speed", ("steps_per_s", "steps / s"), None),
    ]
    steps = col("steps")
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), layout="constrained")
    # Room between the columns: a twin axis's label would touch the next panel's.
    fig.get_layout_engine().set(wspace=0.06)
    for k, (ax, (name, left, right)) in enumerate(zip(axes.flat, panels, strict=True)):
        y = col(left[0])
        ok = ~np.isnan(y)  # episode means are NaN in updates where no episode ended
        ax.plot(steps[ok], y[ok], ".-" if left[0].endswith("_mean") else "-", color=f"C{2 * k}")
        ax.set_ylabel(left[1], color=f"C{2 * k}")
        if right is not None:
            twin = ax.twinx()
            twin.plot(steps, col(right[0]), color=f"C{2 * k + 1}")
            twin.set_ylabel(right[1], color=f"C{2 * k + 1}")
            if right[0] == "info_hit":
                twin.set_ylim(0, 1)
        ax.set_title(name)
    axes[1, 0].set_ylim(-1, 1)
    axes[1, 0].axhline(0, color="0.7", lw=0.8)
    axes[1, 2].set_ylim(bottom=0)
    for ax in axes.flat:
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    write_bytes(path, buffer.getvalue())


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------
def field_docs(cls: type) -> dict[str, str]:
    """The docstrings written under the fields of a dataclass, by field name (from its source)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, following in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[node.target.id] = " ".join(following.value.value.split())
    return docs


class _Parser(ArgumentParser):  # threecc's: --version, defaults in --help, -1 as a value
    def error(self, message: str) -> typing.NoReturn:
        # One line, not argparse's usage block: the message says what to fix.
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _optional_float(text: str) -> float | None:
    if text.lower() in ("none", "null", "off"):
        return None
    return float(text)


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m rl.train``: one option per :class:`PPOSettings` field."""
    parser = _Parser(
        prog="python -m rl.train",
        description="Train a PPO agent; see the rl.train module documentation for the run folder.",
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--preset",
        choices=list(PRESETS),
        default="default",
        help="named settings to start from; the options below override them (default: default)",
    )
    run.add_argument("--run-dir", type=Path, help="folder of the run (default: runs/<env>-...)")
    run.add_argument(
        "--resume",
        type=Path,
        metavar="RUN_DIR",
        help="continue this run exactly; its checkpoint.pt is read as data (tensors and plain "
        "values, never pickled code), so a run folder from elsewhere is safe to resume",
    )
    run.add_argument(
        "--max-updates", type=int, help="stop after this many updates (continue with --resume)"
    )
    run.add_argument(
        "--checkpoint-every",
        type=int,
        help="write the checkpoint (and metrics.csv, learning_curve.png) every N updates",
    )
    run.add_argument(
        "--checkpoint-seconds",
        type=float,
        default=30.0,
        help="... and at least every S seconds (default: 30); always at the end",
    )
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    docs = field_docs(PPOSettings)
    hints = typing.get_type_hints(PPOSettings)
    defaults = PPOSettings()
    group = parser.add_argument_group("settings (defaults of the 'default' preset)")
    for f in dataclasses.fields(PPOSettings):
        flag = "--" + f.name.replace("_", "-")
        hint = hints[f.name]
        default = getattr(defaults, f.name)
        kwargs: dict[str, Any] = {"default": argparse.SUPPRESS, "dest": f.name}
        if hint is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        elif hint is int:
            kwargs["type"] = int
        elif hint is float:
            kwargs["type"] = float
        elif hint == float | None:
            kwargs["type"] = _optional_float
            kwargs["metavar"] = "FLOAT|none"
        elif hint == str | None:
            kwargs["type"] = str
            kwargs["metavar"] = "PATH"
        elif hint is str:
            kwargs["type"] = str
        elif typing.get_origin(hint) is dict:
            kwargs["type"] = json_object
            kwargs["metavar"] = "JSON"
            default = json.dumps(default)
        elif typing.get_origin(hint) is tuple:
            kwargs["nargs"] = "*"
            default = " ".join(default)
        else:  # pragma: no cover - a new field type needs a parser here
            raise TypeError(f"no command-line parser for {f.name}: {hint}")
        kwargs["help"] = f"{docs.get(f.name, '')} (default: {default})".replace("%", "%%")
        group.add_argument(flag, **kwargs)
    return parser


def _given_settings(args: argparse.Namespace) -> dict[str, Any]:
    names = {f.name for f in dataclasses.fields(PPOSettings)}
    return {k: v for k, v in vars(args).items() if k in names}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m rl.train``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        given = _given_settings(args)
        progress = not args.no_progress
        if args.resume is not None:
            if args.run_dir is not None:
                raise _BadInput("give either --resume RUN_DIR or --run-dir, not both")
            check = None
            if given or args.preset != "default":
                # Only the options actually given are compared with the run's settings.
                saved = _load_checkpoint(args.resume / "checkpoint.pt")["settings"]
                base = PRESETS[args.preset] if args.preset != "default" else {}
                check = PPOSettings(**{**saved, **base, **given})
            run_dir = resume(
                args.resume,
                settings=check,
                max_updates=args.max_updates,
                checkpoint_every=args.checkpoint_every,
                checkpoint_seconds=args.checkpoint_seconds,
                progress=progress,
            )
        else:
            settings = PPOSettings.preset(args.preset, **given)
            run_dir = args.run_dir if args.run_dir is not None else default_run_dir(settings)
            run_dir = train(
                settings,
                run_dir,
                max_updates=args.max_updates,
                checkpoint_every=args.checkpoint_every,
                checkpoint_seconds=args.checkpoint_seconds,
                progress=progress,
                command=["python", "-m", "rl.train", *argv],
            )
    except KeyboardInterrupt:
        return 130
    except (ValueError, gym.error.Error, OSError) as error:
        message = " ".join(str(error).split())
        print(f"{parser.prog}: error: {message}", file=sys.stderr)
        return 2
    print(run_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
