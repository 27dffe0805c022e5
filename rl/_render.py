"""Matplotlib 3-D frames of the pointing task, and writing an episode to GIF or MP4."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np

from threecc.files import atomic_path

#: View box in the world frame (m): the reach of the arm and the training zones.
XLIM, YLIM, ZLIM = (-0.3, 0.95), (-0.6, 0.5), (-0.9, 0.45)
_CIRCLE = np.linspace(0.0, 2.0 * np.pi, 25)
#: Targets drawn at most (a layout may have more; the current one is always drawn).
_MAX_RINGS = 32
# A sketch of the body for orientation (not simulated): shoulders, neck and trunk, m.
_BODY = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.0, 0.36, 0.0],
        [0.0, 0.18, 0.0],
        [0.0, 0.18, 0.25],
        [0.0, 0.18, 0.0],
        [0.0, 0.18, -0.55],
    ]
)


class Renderer:
    """Draws one environment of a :class:`rl._core.PointingCore` into an RGB array.

    The figure and its artists are made once and updated for every frame, which keeps a
    frame at a few tens of milliseconds.
    """

    def __init__(self, width: int = 480, height: int = 480, dpi: int = 80):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        ax = self.axes = self.figure.add_axes((-0.03, 0.0, 1.06, 0.95), projection="3d")
        ax.set_xlim(*XLIM)
        ax.set_ylim(*YLIM)
        ax.set_zlim(*ZLIM)
        ax.set_box_aspect((XLIM[1] - XLIM[0], YLIM[1] - YLIM[0], ZLIM[1] - ZLIM[0]), zoom=0.98)
        for axis, label in (
            (ax.xaxis, "x forward (m)"),
            (ax.yaxis, "y left (m)"),
            (ax.zaxis, "z up (m)"),
        ):
            axis.set_label_text(label, fontsize=8)
            axis.set_tick_params(labelsize=7, pad=0)
        ax.view_init(elev=18.0, azim=-130.0)
        ax.plot(*_BODY.T, color="0.7", lw=3, solid_capstyle="round")
        (self.arm_line,) = ax.plot([], [], [], "-o", color="tab:blue", lw=4, ms=5)
        (self.tip,) = ax.plot([], [], [], "o", color="k", ms=4)
        self.circles = [ax.plot([], [], [], color="0.45", lw=1.2)[0] for _ in range(_MAX_RINGS)]
        self.current = Poly3DCollection([np.zeros((3, 3))], facecolor="tab:red", alpha=0.8)
        ax.add_collection3d(self.current)
        self.title = self.figure.text(0.5, 0.95, "", ha="center", fontsize=10)

    def draw(self, core, i: int) -> np.ndarray:
        """The frame of environment `i`: arm, targets, current target; (H, W, 3) uint8."""
        pts = np.vstack([np.zeros(3), core.segments[i, :9].reshape(3, 3)])
        self.arm_line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
        self.tip.set_data_3d(pts[3:, 0], pts[3:, 1], pts[3:, 2])
        task = core.task[i]  # a record of the task's fields (rl._kernels.TASK)
        k = int(task["n_targets"])
        for c, circle in enumerate(self.circles):
            circle.set_visible(c < k)
        for circle, centre, radius in zip(
            self.circles, core.targets[i, :k], core.radii[i, :k], strict=False
        ):
            circle.set_data_3d(
                np.full(_CIRCLE.size, centre[0]),
                centre[1] + radius * np.cos(_CIRCLE),
                centre[2] + radius * np.sin(_CIRCLE),
            )
        radius = float(task["radius"])
        ring_y = radius * np.cos(_CIRCLE)
        ring_z = radius * np.sin(_CIRCLE)
        time = task["steps"] * core.dt
        fatigue = float(core.fatigue.MF[i].max())
        if task["resting"]:
            self.current.set_visible(False)
            state = "rest"
        else:
            centre = task["target"]
            disk = np.column_stack(
                [np.full(_CIRCLE.size, centre[0]), centre[1] + ring_y, centre[2] + ring_z]
            )
            self.current.set_verts([disk])
            hit = np.linalg.norm(centre - core.segments[i, 6:9]) <= radius
            self.current.set_facecolor("tab:green" if hit else "tab:red")
            self.current.set_visible(True)
            state = f"target {task['target_index']}" + (" (hit)" if hit else "")
        self.title.set_text(f"t = {time:6.2f} s   {state}   max M_F = {fatigue:4.1f} %MVC")
        self.canvas.draw()
        rgba = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])

    def close(self) -> None:
        self.figure.clear()


def ready_renderer(render_mode: str | None, core, renderer: Renderer | None) -> Renderer | None:
    """The renderer to draw `core`'s frames with, made at the first call; None without a mode.

    Shared by :meth:`rl.PointingEnv.render` and the batched environment's: without a render
    mode it warns (Gymnasium's convention) and returns None; before the first reset it raises
    :class:`gymnasium.error.ResetNeeded`.
    """
    import gymnasium as gym

    if render_mode is None:
        gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
        return None
    if core.arms[0] is None:
        raise gym.error.ResetNeeded("call reset() before render()")
    return Renderer() if renderer is None else renderer


def write_video(frames, path, fps: float = 10.0) -> Path:
    """Write RGB frames to an animated GIF (Pillow) or an MP4 (ffmpeg), atomically.

    Parameters
    ----------
    frames : sequence of ndarray, each (H, W, 3) uint8
    path : str or Path
        Ends in ``.gif`` or ``.mp4``.
    fps : float, default 10
        Frames per second (> 0).

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        For an unknown suffix, no frames, frames of different or wrong shapes, or `fps` <= 0.
    RuntimeError
        For ``.mp4`` when no ``ffmpeg`` executable is on the PATH.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"path must end in .gif or .mp4, got {path.name!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps!r}")
    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise ValueError("frames is empty")
    shape = frames[0].shape
    if len(shape) != 3 or shape[2] != 3 or any(f.shape != shape for f in frames):
        raise ValueError(f"frames must all be (H, W, 3) RGB arrays of one shape, got {shape}")
    frames = [np.clip(f, 0, 255).astype(np.uint8) for f in frames]
    ffmpeg = shutil.which("ffmpeg")
    if suffix == ".mp4" and ffmpeg is None:
        raise RuntimeError(
            "writing .mp4 needs the ffmpeg executable on the PATH (e.g. apt-get install "
            "ffmpeg); write a .gif instead"
        )
    with atomic_path(path) as tmp:
        if suffix == ".gif":
            from PIL import Image

            images = [Image.fromarray(f) for f in frames]
            images[0].save(
                tmp,
                format="GIF",
                save_all=True,
                append_images=images[1:],
                duration=max(round(1000.0 / fps), 10),
                loop=0,
            )
        else:
            height, width = shape[0] - shape[0] % 2, shape[1] - shape[1] % 2  # yuv420p
            command = [
                ffmpeg,
                "-y",
                "-loglevel",
                "error",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-s",
                f"{width}x{height}",
                "-r",
                f"{fps}",
                "-i",
                "-",
                "-pix_fmt",
                "yuv420p",
                "-vcodec",
                "libx264",
                "-f",
                "mp4",
                str(tmp),
            ]
            data = b"".join(np.ascontiguousarray(f[:height, :width]).tobytes() for f in frames)
            subprocess.run(command, input=data, check=True, capture_output=True)
    return path


def record_episode(
    env,
    path,
    policy: Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    seed: int | None = None,
    options: dict | None = None,
    max_steps: int | None = None,
    fps: float | None = None,
) -> Path:
    """Run one episode of `env` and write it to an animated GIF or MP4.

    Parameters
    ----------
    env : rl.PointingEnv (or a gymnasium wrapper of one)
        Made with ``render_mode="rgb_array"``.
    path : str or Path
        Output file, ``.gif`` or ``.mp4``; written atomically.
    policy : callable, optional
        ``policy(observation) -> action``; default the zero action (the arm relaxes).
    seed, options
        Passed to ``env.reset``.
    max_steps : int, optional
        Stop after this many steps if the episode has not ended; default the registration's
        ``max_episode_steps`` where `env` was made with :func:`gymnasium.make`, else 1000.
    fps : float, optional
        Frames per second; default real time (``1 / env.dt``).

    Returns
    -------
    Path
        The file written.

    Examples
    --------
    >>> import rl
    >>> env = rl.PointingEnv(render_mode="rgb_array")
    >>> rl.record_episode(env, "relax.gif", seed=0, max_steps=20)  # doctest: +SKIP
    PosixPath('relax.gif')
    """
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("env must be made with render_mode='rgb_array'")
    if max_steps is not None and (isinstance(max_steps, bool) or int(max_steps) < 1):
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    if max_steps is None:
        spec = getattr(env, "spec", None)
        max_steps = getattr(spec, "max_episode_steps", None) or 1000
    obs, _ = env.reset(seed=seed, options=options)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    frames = [env.render()]
    steps = 0
    while steps < max_steps:
        action = zero if policy is None else policy(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        frames.append(env.render())
        steps += 1
        if terminated or truncated:
            break
    if fps is None:
        fps = float(env.metadata.get("render_fps", 10.0))
    return write_video(frames, path, fps)
