"""A 3-D animation of saved agents' flights (glider-sweep animate, and the paper
preset's figures/flight_all_cue_agent.gif).

Each evaluation start gets a 3-D panel: the flight path over a map of the updraft
V_w on the ground, its ground track, the thermal centre, the start, and the glider
drawn as a small airframe rotated by its roll, pitch and yaw. Below, altitude h (m)
and specific energy e = g h + V_a^2 / 2 (J/kg, the reward's energy, paper eq. 12)
over time. The agent flies with the study's machinery (stages.fly.fly,
spec.eval_params), so a frame shows the state at the end of a 1 s agent step.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from glider_jax.state import body_to_ned  # noqa: E402
from sweeps.analysis.figures import START_COLOURS  # noqa: E402
from sweeps.spec import EVAL_STARTS, cue_label, eval_params  # noqa: E402
from sweeps.stages.fly import RolloutBatch, flight_labels, fly  # noqa: E402
from sweeps.storage.atomic import atomic_path  # noqa: E402

#: Suffixes animate writes, and the matplotlib writer each needs.
WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}
#: The airframe outline in body axes (x forward, y right wing, z down), m, from
#: docs/airframe.md (Mass and geometry: span 4.95 m, fuselage 1.9 m, tails 0.845
#: and 0.33 m); drawn enlarged so it shows at the scale of the flight.
_WING = np.array([[0.25, -2.475, 0.0], [0.25, 2.475, 0.0], [0.05, 2.475, 0.0],
                  [-0.05, 0.0, 0.0], [0.05, -2.475, 0.0]])
_TAIL_H = np.array([[-1.1, -0.42, 0.0], [-1.1, 0.42, 0.0], [-1.3, 0.42, 0.0],
                    [-1.3, -0.42, 0.0]])
_TAIL_V = np.array([[-1.05, 0.0, 0.0], [-1.3, 0.0, -0.5], [-1.35, 0.0, -0.5],
                    [-1.3, 0.0, 0.0]])
_FUSELAGE = np.array([[0.6, 0.0, 0.0], [-1.3, 0.0, 0.0]])
_SPAN = 4.95
#: GIF palette: this many colours, and one more index for "unchanged".
_COLOURS = 127
_CLEAR = 127


@dataclass
class Flight:
    """One flight, states 0..n (0: the start; k: the end of agent step k)."""

    start: int  # index into EVAL_STARTS
    label: str
    pos_ned: np.ndarray  # (n + 1, 3) m
    euler: np.ndarray  # (n + 1, 3) rad: roll, pitch, yaw
    altitude: np.ndarray  # (n + 1,) m
    energy: np.ndarray  # (n + 1,) J/kg, g h + V_a^2 / 2
    terminated: bool  # ended by a break condition before 100 s

    @property
    def n(self) -> int:
        return len(self.altitude) - 1


def frame_steps(n_steps: int, stride: int) -> list[int]:
    """The states drawn for a flight of ``n_steps`` agent steps: every
    ``stride``-th from the start, and the last."""
    steps = list(range(0, n_steps + 1, stride))
    return steps if steps[-1] == n_steps else [*steps, n_steps]


def fly_agent(policy, table, agent: int, starts, key: jax.Array, env=None
              ) -> tuple[list[Flight], object]:
    """Fly ``agent`` (an index into ``table``) from ``starts`` (indices into
    EVAL_STARTS) with its own cues in ``env`` (sweeps.recipe.flight_env of the run's
    spec); returns the flights and the updraft."""
    batch = RolloutBatch()
    cues = table[agent].cues
    for s in starts:
        batch.add(agent, eval_params(EVAL_STARTS[s], cues),
                  **flight_labels("animate", cue_label(cues), s, EVAL_STARTS[s]))
    flown = fly(policy, batch, key, env=env, label="animate")
    traj = flown["trajectory"]
    info = traj["info"]
    flights = []
    for i, s in enumerate(starts):
        p = batch.params[i]
        n = int(traj["valid"][i].sum())
        g = float(p.airframe.gravity)
        start_pos = np.array([p.start_x, p.start_y, -p.start_altitude], float)
        pos = np.vstack([start_pos, info["pos_ned"][i, :n]])
        euler = np.vstack([[0.0, 0.0, float(p.start_heading)], info["euler"][i, :n]])
        h = np.concatenate([[p.start_altitude], info["altitude"][i, :n]])
        v = np.concatenate([[p.start_airspeed], info["airspeed"][i, :n]])
        x, y = EVAL_STARTS[s]
        flights.append(Flight(s, f"start {s}: ({x:.0f}, {y:.0f}) m", pos, euler, h,
                              g * h + 0.5 * v ** 2,
                              bool(traj["terminated"][i, :n].any())))
    return flights, batch.params[0].updraft


def _updraft_map(updraft, east, north) -> np.ndarray:
    """V_w (m/s, up) on a grid of east x north positions, at the ground."""
    e, n = np.meshgrid(east, north)
    pos = np.stack([n, e, np.zeros_like(e)], axis=-1)
    return -np.asarray(updraft.wind_ned(pos, 0.0))[..., 2]


def _airframe(pos, euler, size, axis_scale):
    """The outline's polygons and fuselage line in plot coordinates (east, north,
    up) at ``pos`` (NED), rotated by ``euler``, span ``size`` plot metres."""
    c_nb = np.asarray(body_to_ned(np.asarray(euler, np.float32)))
    k = size / _SPAN

    def place(points):
        ned = points @ c_nb.T * k
        enu = np.stack([ned[:, 1], ned[:, 0], -ned[:, 2]], axis=-1) * axis_scale
        return enu + np.array([pos[1], pos[0], -pos[2]])

    return [place(_WING), place(_TAIL_H), place(_TAIL_V)], place(_FUSELAGE)


def render(flights: list[Flight], updraft, out: Path, title: str, stride: int = 2,
           dpi: int = 80, fps: int = 8) -> int:
    """Write the animation of ``flights`` to ``out`` (.gif or .mp4); returns the
    number of frames."""
    steps = frame_steps(max(f.n for f in flights), stride)
    fig, draw = _figure(flights, updraft, title)
    with atomic_path(out) as tmp:
        if out.suffix == ".gif":
            _write_gif(fig, draw, steps, tmp, fps, dpi)
        else:
            writer = animation.FFMpegWriter(fps=fps)
            with writer.saving(fig, str(tmp), dpi):
                for k in steps:
                    draw(k)
                    writer.grab_frame()
    plt.close(fig)
    return len(steps)


def _write_gif(fig, draw, steps, path: Path, fps: int, dpi: int) -> None:
    """The frames on one shared palette without dithering; after the first, a
    frame keeps only the pixels that changed (the rest transparent, over the
    frame before), so the GIF stays small."""
    from PIL import Image

    fig.set_dpi(dpi)
    rgb = []
    for k in steps:
        draw(k)
        fig.canvas.draw()
        rgb.append(np.array(np.asarray(fig.canvas.buffer_rgba())[..., :3]))
    palette = Image.fromarray(rgb[-1]).quantize(colors=_COLOURS,
                                                method=Image.Quantize.MEDIANCUT)
    index = [np.asarray(Image.fromarray(f).quantize(palette=palette,
                                                    dither=Image.Dither.NONE))
             for f in rgb]
    frames = [index[0]] + [np.where(b == a, _CLEAR, b)
                           for a, b in zip(index, index[1:], strict=False)]
    images = []
    for f in frames:
        im = Image.fromarray(f.astype(np.uint8), mode="P")
        im.putpalette(palette.getpalette())
        images.append(im)
    images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                   duration=round(1000 / fps), transparency=_CLEAR, disposal=1,
                   optimize=False)


def _figure(flights: list[Flight], updraft, title: str):
    """The figure and draw(k), which puts every flight at its state k (or its
    last, for a flight that ended earlier)."""
    ncol = len(flights)
    colours = [START_COLOURS[f.start] for f in flights]  # as in the figures
    allpos = np.vstack([f.pos_ned for f in flights])
    cx, cy = float(getattr(updraft, "x_c", 0.0)), float(getattr(updraft, "y_c", 0.0))
    half = 1.1 * max(np.abs(allpos[:, 0] - cx).max(), np.abs(allpos[:, 1] - cy).max(),
                     30.0)
    east = np.linspace(cy - half, cy + half, 60)
    north = np.linspace(cx - half, cx + half, 60)
    top = 1.08 * max(f.altitude.max() for f in flights)
    box = (1.0, 1.0, 1.15)
    squeeze = (top / box[2]) / (2 * half)  # plot m of height per m across
    axis_scale = np.array([1.0, 1.0, squeeze])
    size = 0.2 * 2 * half
    vertical = (f"heights drawn x{1 / squeeze:.1f}" if squeeze < 1 else
                f"heights drawn 1/{squeeze:.1f}") + " of the horizontal scale"

    fig = plt.figure(figsize=(0.8 + 4.2 * ncol, 7.6))
    grid = fig.add_gridspec(3, ncol, height_ratios=[5, 1, 1], hspace=0.45,
                            left=0.1, right=0.87, top=0.9, bottom=0.1)
    fig.suptitle(title, fontsize=9)
    fig.text(0.5, 0.005,
             "coloured line: flight path (dotted: its ground track); glider: the "
             f"airframe x{size / _SPAN:.0f}, rotated by roll, pitch, yaw;\n"
             "black dot: start; black line: thermal centre; ground: V_w (m/s, the "
             f"same at every altitude); {vertical}",
             ha="center", va="bottom", fontsize=7)
    field = _updraft_map(updraft, east, north)
    levels = np.arange(0.0, np.ceil(max(float(field.max()), 1.0)) + 1.0)
    ax_h = fig.add_subplot(grid[1, :])
    ax_e = fig.add_subplot(grid[2, :], sharex=ax_h)
    art = []
    for j, f in enumerate(flights):
        ax = fig.add_subplot(grid[0, j], projection="3d")
        cs = ax.contourf(east, north, field, levels=levels, zdir="z", offset=0.0,
                         cmap="Oranges")
        ax.plot([cy, cy], [cx, cx], [0, top], "k-", lw=1.2)
        ax.scatter([f.pos_ned[0, 1]], [f.pos_ned[0, 0]], [f.altitude[0]], color="k",
                   s=18, depthshade=False)
        ax.set(xlim=(cy - half, cy + half), ylim=(cx - half, cx + half),
               zlim=(0, top))
        ax.set_xlabel("east (m)", fontsize=7, labelpad=-4)
        ax.set_ylabel("north (m)", fontsize=7, labelpad=-4)
        ax.set_zlabel("altitude (m)", fontsize=7, labelpad=-2)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_pane_color((1, 1, 1, 0))
        ax.set_box_aspect(box, zoom=1.2)
        ax.view_init(elev=22, azim=-60)
        ax.tick_params(labelsize=6, pad=-2)
        path, = ax.plot([], [], [], color=colours[j], lw=1.4)
        track, = ax.plot([], [], [], color=colours[j], lw=1.0, ls=":", zorder=5)
        body = Poly3DCollection([], facecolor=colours[j], edgecolor="k", lw=0.4)
        ax.add_collection3d(body)
        fuselage, = ax.plot([], [], [], color="k", lw=1.5)
        ax_h.plot(np.arange(f.n + 1), f.altitude, color=colours[j], lw=0.8,
                  alpha=0.35)
        ax_e.plot(np.arange(f.n + 1), f.energy, color=colours[j], lw=0.8, alpha=0.35)
        dot_h, = ax_h.plot([], [], "o", color=colours[j], ms=5, label=f.label)
        dot_e, = ax_e.plot([], [], "o", color=colours[j], ms=5)
        art.append((ax, f, colours[j], path, track, body, fuselage, dot_h, dot_e))
    bar = fig.colorbar(cs, cax=fig.add_axes((0.93, 0.5, 0.012, 0.22)))
    bar.set_label("V_w (m/s)", fontsize=7)
    bar.ax.tick_params(labelsize=6)
    ax_h.set_ylabel("h (m)", fontsize=8)
    ax_h.set_title("altitude (faint: the whole flight; dot: now)", fontsize=8)
    ax_e.set_ylabel("e (J/kg)", fontsize=8)
    ax_e.set_xlabel("t (s)", fontsize=8)
    ax_e.set_title("specific energy e = g h + V_a^2 / 2", fontsize=8)
    for ax in (ax_h, ax_e):
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    ax_h.legend(fontsize=7, loc="upper left")

    def draw(k: int) -> None:
        for ax, f, colour, path, track, body, fuselage, dot_h, dot_e in art:
            i = min(k, f.n)
            p = f.pos_ned[: i + 1]
            path.set_data_3d(p[:, 1], p[:, 0], -p[:, 2])
            track.set_data_3d(p[:, 1], p[:, 0], np.full(len(p), 0.01 * top))
            polys, line = _airframe(f.pos_ned[i], f.euler[i], size, axis_scale)
            body.set_verts(polys)
            fuselage.set_data_3d(line[:, 0], line[:, 1], line[:, 2])
            dot_h.set_data([i], [f.altitude[i]])
            dot_e.set_data([i], [f.energy[i]])
            roll, pitch, _ = np.degrees(f.euler[i])
            end = " (ended: break condition)" if i == f.n and f.terminated else ""
            ax.set_title(f"{f.label}\nt = {i} s{end}\nh = {f.altitude[i]:.0f} m, "
                         f"e = {f.energy[i]:.0f} J/kg\nroll {roll:+.0f} deg, pitch "
                         f"{pitch:+.0f} deg", fontsize=8, color=colour)

    return fig, draw
