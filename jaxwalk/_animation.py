"""Stick-figure drawings and films of a simulated walk (the paper's Fig. 3)."""

import shutil
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._models import AbstractWalker
from ._simulate import Simulation, to_world

if TYPE_CHECKING:
    # matplotlib is imported when a figure is drawn, not with jaxwalk.
    import matplotlib.animation
    import matplotlib.axes
    import matplotlib.figure

__all__ = ["Frames", "frames", "stick_figure", "snapshots", "animate"]

# Physical legs alternate between stance and swing each step; colour them by leg.
LEG_COLOURS = ("tab:blue", "tab:orange")


class Frames:
    """A walk resampled at uniform times, ready to draw.

    - `t`: `(F,)` frame times, s (uniform, from the first heel strike).
    - `points`: dict of `(F, 2)` world-frame positions, m (`hip`, `stance_knee`,
      `swing_knee`, `stance_center`, `swing_center`) and `(F, 2)` world-frame unit
      vectors `stance_down`, `swing_down` (from each foot's arc centre to its sole).
    - `step`: `(F,)` index of the step each frame belongs to (legs swap every step).
    - `foot_radius`, `slope`, `leg_length`: m, rad, m.
    """

    def __init__(self, t, points, step, foot_radius, slope, leg_length):
        self.t, self.points, self.step = t, points, step
        self.foot_radius, self.slope, self.leg_length = foot_radius, slope, leg_length

    def __len__(self):
        return len(self.t)

    def pose(self, i):
        """Dict of `(2,)` positions of frame `i`, plus its step index."""
        return {k: v[i] for k, v in self.points.items()}, int(self.step[i])


def _world_down(q, slope):
    # Slope-frame unit vector from a segment's proximal to distal end, to world.
    return np.asarray(to_world(np.stack([np.sin(q), -np.cos(q)], axis=-1), slope))


def frames(
    sim: Simulation,
    model: AbstractWalker,
    *,
    fps: float = 25.0,
    rate: float = 1.0,
    count: int | None = None,
) -> "Frames":
    """Resample a `jaxwalk.Simulation` of `model` at uniform times.

    `fps` frames per second of film, played at `rate` × real time; or exactly
    `count` frames over the walk. Only completed steps are used.

    **Returns:** a `Frames`. Raises `ValueError` if no step completed.
    """
    alive = np.asarray(sim.alive)
    n = int(np.argmin(alive)) if not alive.all() else len(alive)
    if n == 0:
        raise ValueError(
            "the simulation has no completed step to draw (the walker fell on the "
            f"first step: {sim.result!r}); simulate from a gait or a nearby state"
        )
    t_steps = np.asarray(sim.t)[:n]
    t = t_steps.reshape(-1)
    order = np.argsort(t, kind="stable")
    t = t[order]
    step = np.repeat(np.arange(n), t_steps[0].size)[order]
    flat = {k: np.asarray(v)[:n].reshape(-1, 2)[order] for k, v in sim.points.items()}
    q = np.asarray(sim.q)[:n].reshape(-1, 3)[order]
    slope = float(model.slope)
    flat["stance_down"] = _world_down(q[:, 0], slope)
    flat["swing_down"] = _world_down(q[:, 2], slope)
    if count is None:
        if not (fps > 0 and rate > 0):
            raise ValueError(f"fps and rate must be positive, got {fps!r}, {rate!r}")
        count = int(np.floor((t[-1] - t[0]) * fps / rate)) + 1
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count!r}")
    tf = np.linspace(t[0], t[-1], count) if count > 1 else t[:1]
    # Each frame takes the latest sample at or before its time within the same step
    # (linear interpolation between samples; impacts are jumps in velocity only).
    idx = np.clip(np.searchsorted(t, tf, side="right") - 1, 0, len(t) - 1)
    nxt = np.clip(idx + 1, 0, len(t) - 1)
    same = step[nxt] == step[idx]
    span = np.where(t[nxt] > t[idx], t[nxt] - t[idx], 1.0)
    w = np.where(same, np.clip((tf - t[idx]) / span, 0.0, 1.0), 0.0)[:, None]
    pts = {k: (1 - w) * v[idx] + w * v[nxt] for k, v in flat.items()}
    for k in ("stance_down", "swing_down"):
        pts[k] /= np.linalg.norm(pts[k], axis=-1, keepdims=True)
    return Frames(
        tf,
        pts,
        step[idx],
        float(getattr(model, "foot_radius", 0.0)),
        slope,
        float(model.length()),
    )


def _foot_arc(center, down, radius, half_angle):
    a0 = np.arctan2(down[1], down[0])
    a = np.linspace(a0 - half_angle, a0 + half_angle, 24)
    return center[None, :] + radius * np.stack([np.cos(a), np.sin(a)], axis=-1)


def stick_figure(
    pose: dict[str, np.ndarray],
    step: int,
    *,
    ax: "matplotlib.axes.Axes",
    foot_radius: float,
    alpha: float = 1.0,
    foot_angle: float = 0.4,
    lw: float = 2.0,
) -> list:
    """Draw one pose (a `Frames.pose`) into `ax`: both legs with knees, the hip, and
    round feet as arcs of `foot_radius` (m) spanning ±`foot_angle` rad. Returns the
    list of matplotlib artists."""
    artists = []
    for side, leg in (("stance", step % 2), ("swing", (step + 1) % 2)):
        hip, knee = pose["hip"], pose[f"{side}_knee"]
        center, down = pose[f"{side}_center"], pose[f"{side}_down"]
        sole = center + foot_radius * down
        xy = np.stack([hip, knee, sole])
        colour = LEG_COLOURS[leg]
        artists += ax.plot(*xy.T, "-", color=colour, lw=lw, alpha=alpha)
        artists += ax.plot(*knee, "o", color=colour, ms=3 * lw / 2, alpha=alpha)
        if foot_radius > 0:
            arc = _foot_arc(center, down, foot_radius, foot_angle)
            artists += ax.plot(*arc.T, "-", color=colour, lw=lw, alpha=alpha)
    artists += ax.plot(*pose["hip"], "o", color="k", ms=2.5 * lw, alpha=alpha)
    return artists


def _ground(ax, frames, pad):
    x = np.array(
        [
            frames.points["hip"][:, 0].min() - pad,
            frames.points["hip"][:, 0].max() + pad,
        ]
    )
    (line,) = ax.plot(x, -np.tan(frames.slope) * x, "k-", lw=1.0)
    ax.fill_between(
        x, -np.tan(frames.slope) * x, -np.tan(frames.slope) * x - pad, color="0.9"
    )
    return line


def snapshots(
    sim: Simulation,
    model: AbstractWalker,
    *,
    count: int = 8,
    ax: "matplotlib.axes.Axes | None" = None,
    path: str | Path | None = None,
    dpi: int = 100,
) -> "matplotlib.figure.Figure":
    """The walk as a strip of `count` poses at uniform times along the slope (like
    the paper's Fig. 3), later poses darker. Writes a PNG to `path` if given.

    **Returns:** the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    fr = frames(sim, model, count=count)
    if ax is None:
        _, ax = plt.subplots(figsize=(10, 3))
    L = fr.leg_length
    _ground(ax, fr, 0.6 * L)
    for i in range(len(fr)):
        pose, step = fr.pose(i)
        stick_figure(
            pose,
            step,
            ax=ax,
            foot_radius=fr.foot_radius,
            alpha=0.35 + 0.65 * (i + 1) / len(fr),
            lw=1.5,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("forward (m)")
    ax.set_ylabel("up (m)")
    ax.set_title(f"{len(fr)} poses over {fr.t[-1] - fr.t[0]:.2f} s")
    fig = ax.figure
    if path is not None:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return fig


def animate(
    sim: Simulation,
    model: AbstractWalker,
    path: str | Path | None = None,
    *,
    fps: float = 25.0,
    rate: float = 1.0,
    follow: bool = True,
    dpi: int = 80,
    figsize: tuple[float, float] = (6, 4),
) -> "matplotlib.animation.FuncAnimation":
    """A stick-figure film of a `jaxwalk.Simulation` of `model`.

    `fps` frames per second, played at `rate` × real time; `follow` keeps the hip
    in view (else the whole walk is framed). With `path`, the film is written:
    `.gif` with matplotlib's Pillow writer, `.mp4` with ffmpeg (if installed).

    **Returns:** the `matplotlib.animation.FuncAnimation` (its frame count is
    `len(jaxwalk.plot.frames(sim, model, fps=fps, rate=rate))`).
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation

    if path is not None:
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".gif", ".mp4"):
            raise ValueError(f"cannot write {path}: the film must be .gif or .mp4")
        if suffix == ".mp4" and shutil.which("ffmpeg") is None:
            raise ValueError(
                f"cannot write {path}: MP4 needs ffmpeg on the PATH; write a .gif "
                "instead (Pillow) or install ffmpeg"
            )
    fr = frames(sim, model, fps=fps, rate=rate)
    fig, ax = plt.subplots(figsize=figsize)
    L = fr.leg_length
    _ground(ax, fr, 1.5 * L)
    ax.set_aspect("equal")
    ax.set_xlabel("forward (m)")
    ax.set_ylabel("up (m)")
    hip = fr.points["hip"]
    if not follow:
        ax.set_xlim(hip[:, 0].min() - 0.8 * L, hip[:, 0].max() + 0.8 * L)
        ax.set_ylim(
            -np.tan(fr.slope) * (hip[:, 0].max() + 0.8 * L) - 0.1 * L,
            hip[:, 1].max() + 0.2 * L,
        )
    # At a set height: placed automatically, the title would be laid out again
    # against the moving tick labels in every frame.
    title = ax.set_title("", y=1.0)
    drawn = []

    def draw(i):
        for a in drawn:
            a.remove()
        drawn.clear()
        pose, step = fr.pose(i)
        drawn.extend(stick_figure(pose, step, ax=ax, foot_radius=fr.foot_radius))
        if follow:
            x, y = pose["hip"]
            ax.set_xlim(x - 1.2 * L, x + 1.2 * L)
            ax.set_ylim(y - 1.3 * L, y + 0.3 * L)
        title.set_text(f"t = {fr.t[i] - fr.t[0]:.2f} s, step {step + 1}")
        return drawn

    if path is not None:
        writer = (
            animation.PillowWriter(fps=fps)
            if suffix == ".gif"
            else animation.FFMpegWriter(fps=fps)
        )
        # Each frame drawn once, as the writer grabs it (`FuncAnimation.save`
        # draws every frame twice: to show it, then to grab it).
        with writer.saving(fig, path, dpi):
            for i in range(len(fr)):
                draw(i)
                writer.grab_frame()
    anim = animation.FuncAnimation(
        fig, draw, frames=len(fr), interval=1000.0 / fps, blit=False
    )
    # Rendered (to `path`): no "deleted without rendering" warning for a caller
    # who only wanted the file (as `FuncAnimation.save` marks it).
    anim._draw_was_started = path is not None
    return anim
