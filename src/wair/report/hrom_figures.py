"""Figures and the animation of an HROM run (``wair.sim.hrom``) and of the HROM sweep.

Every figure function takes the run's log (column -> array, the columns of ``wair.sim.schema``)
and returns one matplotlib ``Figure``, which the writers (``wair.report.outputs``) save in the
format asked for (``wair.report.figures.FigureFormat``). Each time-series panel has its legend
right of it, off the data, or says "none in this run" where every curve on it is zero
(``wair.report.figures.finish``). The animation is a GIF in every format, drawn with Pillow
directly (a few ms a frame, no matplotlib in the loop). Angles are shown in degrees, everything
else in SI units.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..params import LEGS, HuskyParams
from .figures import finish, shade, stacked

LEG_COLORS = {"FR": "tab:red", "HR": "tab:orange", "FL": "tab:blue", "HL": "tab:cyan"}


# ----------------------------------------------------------------------------- run figures


def _title(ax, title: str, what: str) -> None:
    """``ax``'s title: the run's ``title`` (plant, controller, slope, mu) and, on a second line, ``what``."""
    ax.set_title(f"{title}\n{what}" if title else what, fontsize=10)


def plot_com(log: dict, vlip_log: dict | None, title: str = "", y0: float = 0.4):
    """VLIP prediction against the HROM's COM: position and velocity along the slope (the VLIP
    run of the same scenario and the reference), and the HROM's COM errors: against the VLIP
    run, against the VLIP's one-step prediction, off the VLIP's height ``y0`` (m) and plane."""
    t = log["t"]
    fig, ax = stacked(3)
    ax[0].plot(t, log["x_ref"], "k--", lw=1, label="reference")
    if vlip_log is not None:
        ax[0].plot(vlip_log["t"], vlip_log["x"], color="tab:green", lw=2.5, alpha=0.6, label="VLIP run")
    ax[0].plot(t, log["x"], color="tab:purple", lw=1.2, label="HROM")
    ax[0].step(t, log["x_cop"], where="post", color="0.6", lw=0.8, label="COP")
    ax[0].set_ylabel("x along slope (m)")
    ax[1].plot(t, log["xdot_ref"], "k--", lw=1, label="reference")
    if vlip_log is not None:
        ax[1].plot(vlip_log["t"], vlip_log["xdot"], color="tab:green", lw=2.5, alpha=0.6, label="VLIP run")
    ax[1].plot(t, log["xdot"], color="tab:purple", lw=1.2, label="HROM")
    ax[1].set_ylabel("xdot along slope (m/s)")
    if vlip_log is not None:
        vx = np.interp(t, vlip_log["t"], vlip_log["x"])
        ax[2].plot(t, 1e3 * (log["x"] - vx), color="tab:purple", label="HROM - VLIP run,\nalong slope")
    ax[2].plot(
        t,
        1e3 * log["model_pred_error"],
        color="tab:green",
        lw=1,
        label="HROM - the controller\nmodel's one-step prediction",
    )
    ax[2].plot(
        t, 1e3 * (log["com_s_z"] - log["com_s_z"][0]), color="tab:brown", lw=1, label="normal height - y0"
    )
    ax[2].plot(t, 1e3 * log["com_s_y"], color="0.5", lw=1, label="lateral")
    shade(ax[2], t, log["thrust_saturated"] > 0, label="thrust saturated")
    ax[2].set_ylabel("COM error (mm)")
    ax[2].set_xlabel("t (s)")
    for a in ax:
        finish(a)
    _title(ax[0], title, "COM: VLIP prediction vs HROM")
    return fig


def plot_attitude(log: dict, bound: float, title: str = ""):
    """Body attitude (paper's Euler angles), its error to the posture target (against the
    ``bound``, rad), angular rates."""
    t = log["t"]
    fig, ax = stacked(3)
    for name, color in (("roll", "tab:red"), ("pitch", "tab:green"), ("yaw", "tab:blue")):
        ax[0].plot(t, np.degrees(log[name]), color=color, label=name)
    slope_pitch = np.degrees(log["pitch"][0] - log["posture_pitch"][0] - log["att_y"][0])
    ax[0].plot(t, slope_pitch + np.degrees(log["posture_pitch"]), "k--", lw=1, label="pitch target")
    ax[0].set_ylabel("body ZYX angles (deg)")
    for name, color in (("att_x", "tab:red"), ("att_y", "tab:green"), ("att_z", "tab:blue")):
        ax[1].plot(t, np.degrees(log[name]), color=color, label=name.replace("att_", "error about "))
    err = np.degrees(np.sqrt(log["att_x"] ** 2 + log["att_y"] ** 2 + log["att_z"] ** 2))
    ax[1].plot(t, err, "k", lw=0.8, label="|error|")
    ax[1].axhline(math.degrees(bound), color="tab:red", ls=":", lw=1, label="bound")
    ax[1].axhline(-math.degrees(bound), color="tab:red", ls=":", lw=1)
    ax[1].set_ylabel("attitude error (deg, world axes)")
    for name, color in (("omega_x", "tab:red"), ("omega_y", "tab:green"), ("omega_z", "tab:blue")):
        ax[2].plot(t, log[name], color=color, label=name)
    ax[2].set_ylabel("angular velocity (rad/s, world)")
    ax[2].set_xlabel("t (s)")
    for a in ax:
        finish(a)
    _title(ax[0], title, "body attitude")
    return fig


def plot_feet(log: dict, mu: float, title: str = ""):
    """Per-foot forces (slope frame) and exact friction-cone margins (friction coefficient ``mu``)."""
    t = log["t"]
    fig, ax = stacked(3)
    for leg in LEGS:
        c = LEG_COLORS[leg]
        on = log[f"contact_{leg}"] > 0
        ax[0].plot(t, np.where(on, log[f"f_{leg}_z"], np.nan), color=c, label=f"{leg} normal")
        ax[0].plot(
            t, np.where(on, log[f"f_{leg}_x"], np.nan), color=c, ls="--", lw=1, label=f"{leg} along slope"
        )
        ax[1].plot(t, np.where(on, log[f"f_{leg}_y"], np.nan), color=c, lw=1, label=leg)
        ax[2].plot(t, log[f"cone_margin_{leg}"], color=c, label=leg)
    ax[0].set_ylabel("foot force (N, slope frame)")
    ax[1].set_ylabel("lateral foot force (N)")
    ax[2].axhline(0.0, color="k", lw=0.8)
    ax[2].set_ylabel(f"cone margin (N)\nmu f_n - |f_t|, mu = {mu:g}")
    ax[2].set_xlabel("t (s)")
    for a in ax:
        finish(a)
    _title(ax[0], title, "foot forces and friction cones (a pair's feet share equally)")
    return fig


def plot_contact(log: dict, title: str = ""):
    """A MuJoCo run's feet: the engine's measured normal force (``mj_f_<leg>_z``) beside the
    commanded one (``f_<leg>_z``), N, slope frame, and each stance foot's slip since touch-down (mm)."""
    t = log["t"]
    fig, ax = stacked(2)
    for leg in LEGS:
        c = LEG_COLORS[leg]
        on = log[f"contact_{leg}"] > 0
        ax[0].plot(
            t, np.where(on, log[f"f_{leg}_z"], np.nan), color=c, ls="--", lw=1, label=f"{leg} commanded"
        )
        ax[0].plot(t, log[f"mj_f_{leg}_z"], color=c, lw=0.8, label=f"{leg} measured")
        ax[1].plot(t, 1e3 * log[f"slip_{leg}"], color=c, label=leg)
    ax[0].set_ylabel("normal foot force (N)")
    ax[1].set_ylabel("slip since touch-down (mm)")
    ax[1].set_xlabel("t (s)")
    for a in ax:
        finish(a)
    _title(ax[0], title, "contact forces, measured by the engine, and slip")
    return fig


def plot_legs(log: dict, params: HuskyParams, title: str = ""):
    """Leg lengths and hip angles against their limits (``params``)."""
    t = log["t"]
    fig, ax = stacked(3)
    for leg in LEGS:
        c = LEG_COLORS[leg]
        stance = log[f"contact_{leg}"] > 0
        for k, (name, scale) in enumerate(
            ((f"l_{leg}", 1.0), (f"phi_{leg}", 180 / math.pi), (f"gamma_{leg}", 180 / math.pi))
        ):
            ax[k].plot(t, log[name] * scale, color=c, lw=0.8, alpha=0.5, label="_swing")
            ax[k].plot(t, np.where(stance, log[name] * scale, np.nan), color=c, lw=1.6, label=leg)
    for value in (params.leg_length_min, params.leg_length_max):
        ax[0].axhline(value, color="k", ls=":", lw=1)
    for k in (1, 2):
        for value in (-params.hip_angle_max, params.hip_angle_max):
            ax[k].axhline(math.degrees(value), color="k", ls=":", lw=1)
    ax[0].plot([], [], color="0.4", lw=1.6, label="bold: stance")
    ax[0].plot([], [], color="0.4", lw=0.8, alpha=0.5, label="thin: swing")
    ax[0].plot([], [], "k:", lw=1, label="limits")
    ax[0].set_ylabel("leg length l (m)")
    ax[1].set_ylabel("phi (deg)")
    ax[2].set_ylabel("gamma (deg)")
    ax[2].set_xlabel("t (s)")
    finish(ax[0])
    for a in ax[1:]:
        finish(a, with_legend=False)  # the legs' colours are the top panel's
    _title(ax[0], title, "leg states against their limits (dotted)")
    return fig


def plot_thrust(
    log: dict,
    f_max: float,
    title: str = "",
    deflection: float = math.pi,
    controller: str = "vlip",
):
    """Each fan's thrust against the limit ``f_max`` (N) and what the task needs, its angle from
    its axis against the cone (``deflection``, rad; pi: free direction), the fans' wrench. Under
    the ``controller`` "hrom-mpc" the MPC chooses the thrusts itself: no eq. 10 force and no
    wrench to allocate, so neither the VLIP's force nor the allocation's need is drawn."""
    vlip = controller != "hrom-mpc"
    t = log["t"]
    fig, ax = stacked(4, 10.0, 10.0)
    for leg in LEGS:
        ax[0].plot(t, log[f"thrust_{leg}_norm"], color=LEG_COLORS[leg], label=f"fan {leg}")
        ax[3].plot(t, np.degrees(log[f"thrust_{leg}_angle"]), color=LEG_COLORS[leg], label=f"fan {leg}")
    if deflection < math.pi:
        ax[3].axhline(math.degrees(deflection), color="tab:red", ls=":", label="cone")
    ax[3].set_ylabel("angle from the\nfan's axis (deg)")
    if vlip:
        ax[0].plot(t, log["thrust_needed_max"], "k", lw=0.8, ls="--", label="largest needed")
    ax[0].axhline(f_max, color="tab:red", ls=":", label="limit")
    shade(ax[0], t, log["thrust_saturated"] > 0, label="saturated")
    ax[0].set_ylabel("|fan thrust| (N)")
    if vlip:
        ax[1].plot(t, log["F_x"], color="tab:green", lw=2.5, alpha=0.5, label="F_x VLIP (eq. 10)")
        ax[1].plot(t, log["F_y"], color="tab:blue", lw=2.5, alpha=0.5, label="F_y VLIP (eq. 10)")
    ax[1].plot(t, log["thrust_F_s_x"], color="tab:green", lw=1, label="HROM along slope")
    ax[1].plot(t, log["thrust_F_s_z"], color="tab:blue", lw=1, label="HROM normal")
    ax[1].plot(t, log["thrust_F_s_y"], color="0.5", lw=1, label="HROM lateral")
    ax[1].set_ylabel("thrusters' force\n(N, slope frame)")
    for name, color in (
        ("wrench_tau_x", "tab:red"),
        ("wrench_tau_y", "tab:green"),
        ("wrench_tau_z", "tab:blue"),
    ):
        ax[2].plot(t, log[name], color=color, label=name.replace("wrench_tau_", "moment about "))
    ax[2].set_ylabel("thrusters' moment\n(N m, world)")
    ax[3].set_xlabel("t (s)")
    for a in ax:
        finish(a)
    _title(ax[0], title, "thrusters")
    return fig


# ----------------------------------------------------------------------------- animation

#: Palette of the animation: 0 white, 1 ink, 2 grey, 3 red (right legs), 4 blue (left legs),
#: 5 orange (thrust), 6 green, 7 the body.
_PALETTE = [255, 255, 255, 40, 40, 40, 150, 150, 150, 200, 60, 60, 60, 110, 200, 230, 140, 30, 90, 170, 90]
_PALETTE += [210, 210, 210]
#: Scale bars of the side and top views (m) and the spacing of the marks along the slope (m).
_SIDE_BAR, _TOP_BAR, _MARKS = 0.2, 0.1, 0.5
#: The body drawn: a box of half-sides 0.175 x 0.15 x 0.06 m (body frame).
_BOX = np.array([[sx * 0.175, sy * 0.15, sz * 0.06] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


class _Views:
    """The animation's two views of the robot on a slope of ``slope`` (rad), in pixels of a
    ``size`` (width, height) frame: the side view (world x right, z up; 1.4 m of world across its
    height, centred on the COM) over the top view (slope frame x right, y up; 0.5 m across)."""

    def __init__(self, slope: float, size: tuple[int, int]):
        from ..geometry import slope_rotation

        self.slope, (self.w, self.h) = slope, size
        self.side_h = int(self.h * 0.68)
        self.side_scale = self.side_h / 1.4  # px per m
        self.top0 = self.side_h + 4
        self.top_scale = (self.h - self.top0) / 0.5  # px per m
        self.r_ws = slope_rotation(slope)

    def side(self, pt: np.ndarray, centre: tuple[float, float]) -> tuple[float, float]:
        """Pixel of a world point in the side view centred on ``centre`` (world x, z of the COM)."""
        s = self.side_scale
        return (self.w / 2 + (pt[0] - centre[0]) * s, self.side_h * 0.55 - (pt[2] - centre[1]) * s)

    def top(self, pt_w: np.ndarray, centre_x: float) -> tuple[float, float]:
        """Pixel of a world point in the top view centred on ``centre_x`` (the COM along the slope, m)."""
        s = self.r_ws.T @ pt_w
        middle = self.top0 + (self.h - self.top0) / 2
        return (self.w / 2 + (s[0] - centre_x) * self.top_scale, middle - s[1] * self.top_scale)

    def slope_marks(self, draw, s_x: float, centre: tuple[float, float]) -> None:
        """The slope's surface in the side view, marked every ``_MARKS`` m with the distance along
        it from the slope frame's origin (``s_x``: the COM's)."""
        r = self.r_ws
        draw.line([self.side(r @ [s_x + d, 0.0, 0.0], centre) for d in (-3.0, 3.0)], fill=2, width=2)
        normal = r @ [0.0, 0.0, 1.0]
        for d in np.arange(math.ceil((s_x - 1.5) / _MARKS) * _MARKS, s_x + 1.5, _MARKS):
            on = r @ [d, 0.0, 0.0]
            draw.line([self.side(on, centre), self.side(on - 0.03 * normal, centre)], fill=1)
            draw.text(self.side(on - 0.07 * normal, centre), f"{d:g} m", fill=1, anchor="mm")

    def scale_bars(self, draw) -> None:
        """A scale bar in each view: ``_SIDE_BAR`` m under the text at the top left (air above the
        slope), ``_TOP_BAR`` m at the top view's lower left."""
        for length, scale, y in ((_SIDE_BAR, self.side_scale, 52), (_TOP_BAR, self.top_scale, self.h - 8)):
            x0, x1 = 8, 8 + length * scale
            draw.line([(x0, y), (x1, y)], fill=1, width=2)
            for x in (x0, x1):
                draw.line([(x, y - 4), (x, y + 4)], fill=1)
            draw.text((x1 + 6, y), f"{length:g} m", fill=1, anchor="lm")


def _legs(draw, view, p_b: np.ndarray, r: np.ndarray, params: HuskyParams, feet, stance) -> None:
    """Each leg from its hip to its foot in one view (``view``: world point -> pixel), bold in stance."""
    for i, leg in enumerate(LEGS):
        color = 3 if leg in ("FR", "HR") else 4
        a, b = view(p_b + r @ params.hip_offsets[i]), view(feet[i])
        rad = 4 if stance[i] else 2
        draw.line([a, b], fill=color, width=3 if stance[i] else 1)
        draw.ellipse([b[0] - rad, b[1] - rad, b[0] + rad, b[1] + rad], fill=color)


def _frame(log: dict, k: int, params: HuskyParams, views: _Views, thrust_scale: float):
    """The animation's frame of the log's row ``k`` (a palette image)."""
    from PIL import Image, ImageDraw

    from ..geometry import rotation_zyx

    img = Image.new("P", (views.w, views.h), 0)
    img.putpalette(_PALETTE + [0] * (768 - len(_PALETTE)))
    draw = ImageDraw.Draw(img)
    p_b = np.array([log["p_x"][k], log["p_y"][k], log["p_z"][k]])
    r = rotation_zyx([log["roll"][k], log["pitch"][k], log["yaw"][k]])
    centre, s_x = (p_b[0], p_b[2]), (views.r_ws.T @ p_b)[0]
    feet = [np.array([log[f"foot_{leg}_{a}"][k] for a in "xyz"]) for leg in LEGS]
    stance = [log[f"contact_{leg}"][k] > 0 for leg in LEGS]
    views.slope_marks(draw, s_x, centre)
    draw.polygon(_hull([views.side(p_b + r @ c, centre) for c in _BOX]), fill=7, outline=1)
    _legs(draw, lambda p: views.side(p, centre), p_b, r, params, feet, stance)
    for i, leg in enumerate(LEGS):
        base = p_b + r @ params.thruster_offsets[i]
        force = np.array([log[f"thrust_{leg}_{a}"][k] for a in "xyz"])
        a, b = views.side(base, centre), views.side(base + thrust_scale * force, centre)
        draw.line([a, b], fill=5, width=2)
        draw.ellipse([b[0] - 2, b[1] - 2, b[0] + 2, b[1] + 2], fill=5)
    draw.rectangle([0, views.top0 - 2, views.w, views.h], fill=0)  # the top view's panel
    draw.line([(0, views.top0 - 2), (views.w, views.top0 - 2)], fill=2)
    draw.polygon(_hull([views.top(p_b + r @ c, s_x) for c in _BOX]), fill=7, outline=1)
    _legs(draw, lambda p: views.top(p, s_x), p_b, r, params, feet, stance)
    qx, qy = views.top(views.r_ws @ [log["x_cop"][k], 0.0, 0.0], s_x)
    draw.line([(qx - 5, qy), (qx + 5, qy)], fill=1)
    draw.line([(qx, qy - 5), (qx, qy + 5)], fill=1)
    views.scale_bars(draw)
    sat = "  THRUST SATURATED" if log["thrust_saturated"][k] > 0 else ""
    draw.text((6, 4), f"t = {log['t'][k]:5.2f} s   slope {math.degrees(views.slope):.0f} deg{sat}", fill=1)
    draw.text((6, 16), "side view: world x-z; marks: distance along the slope", fill=1)
    draw.text(
        (6, 28), f"orange: fan thrust, 0.1 m = {0.1 / thrust_scale:g} N; below: top view, + the COP", fill=1
    )
    return img


def animate(
    log: dict,
    params: HuskyParams,
    slope: float,
    path: Path,
    fps: float = 10.0,
    size: tuple[int, int] = (480, 400),
    thrust_scale: float = 0.01,
) -> Path:
    """GIF (in every figure format): side view (world x-z, the slope inclined, marked with the
    distance along it) and top view (slope frame x-y) of the body, legs (bold: stance; red: right
    legs, blue: left), feet and thrust vectors (orange, ``thrust_scale`` m per N), with a scale bar
    in each view and the time, at ``fps`` frames per second of simulated time (played in real
    time); ``size`` (width, height) pixels. Its path."""
    t = log["t"]
    if len(t) == 0:
        raise ValueError("animate: empty log")
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.01
    stride = max(1, int(round(1.0 / (fps * dt))))
    views = _Views(slope, size)
    frames = [_frame(log, k, params, views, thrust_scale) for k in range(0, len(t), stride)]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path


def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The convex hull of 2D points, in order (the outline of a projected box)."""
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, dtype=float)
    return [tuple(pts[i]) for i in ConvexHull(pts).vertices]


# ----------------------------------------------------------------------------- sweep


def _cell(value) -> float:
    return math.nan if value is None else float(value)


def plot_feasibility(rows: list[dict], f_max: float):
    """Feasibility map of a sweep over (slope, mu) (rows of ``wair.report.outputs.FEASIBILITY_COLUMNS``;
    ``f_max`` the fans' limit, N): the outcome of each climb and what bound first, the thrust it
    needs against the limit, and against the least a climb needs at all; the ``Figure``.

    Outcome: green, the climb succeeds within every limit; yellow, it succeeds (tracking,
    cones, legs and attitude within their bounds) with the thrust saturated at times; red, it
    fails (the label names the check that failed first and when).
    Thrust: the median over the run of the largest fan thrust the task needs (``Allocation.needed``),
    over the limit; the run's maximum in brackets ("cones": some step no thrust within the fans'
    cones could realise).
    Against the statics (``wair.sim.sweep.static_minimum``, same slope, mu, fans and stance): the
    largest fan the closed loop needed (over the steps the cones allowed) over the least largest
    fan, and (below) its median total thrust over the least total; "static: none" where no thrust
    holds the robot, "static: 0" where the feet alone hold it.
    """
    from matplotlib.colors import ListedColormap

    slopes = sorted({r["slope_deg"] for r in rows})
    mus = sorted({r["mu"] for r in rows})
    shape = (len(mus), len(slopes))
    need, need_max, outcome = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    over_static, total_static = np.full(shape, np.nan), np.full(shape, np.nan)
    labels, cones, static_none, static_zero = {}, set(), set(), {}
    for r in rows:
        i, j = mus.index(r["mu"]), slopes.index(r["slope_deg"])
        need[i, j] = _cell(r["thrust_needed_median_N"]) / f_max
        need_max[i, j] = _cell(r["thrust_needed_max_N"]) / f_max
        over_static[i, j], total_static[i, j] = _cell(r["needed_over_static"]), _cell(r["total_over_static"])
        if r.get("cone_limited_steps"):
            cones.add((i, j))
        if r.get("static_min_total_N") is None:
            static_none.add((i, j))
        static_zero[i, j] = r.get("static_min_total_N") == 0.0
        saturated = r["thrust_saturated_fraction"] > 0
        if r["success"]:
            outcome[i, j] = 1 if saturated else 2
            labels[i, j] = "ok\n(thrust sat.)" if saturated else "ok"
        else:
            outcome[i, j] = 0
            labels[i, j] = f"{r['failure']}\nat {r['failure_time_s']:.2f} s" + (
                "\n(thrust sat.)" if saturated else ""
            )
    fig, ax = stacked(3, max(6.0, 1.0 * len(slopes) + 2), 10.5)
    cmap = ListedColormap(["#e8a0a0", "#f2dc8a", "#9fd49f"])
    ax[0].imshow(outcome, origin="lower", cmap=cmap, vmin=-0.5, vmax=2.5, aspect="auto")
    for (i, j), text in labels.items():
        ax[0].text(j, i, text.replace("_", " "), ha="center", va="center", fontsize=6)
    ax[0].set_title("Outcome: green ok, yellow ok with thrust saturated,\nred failed (what failed first)")
    im = ax[1].imshow(need, origin="lower", cmap="viridis", aspect="auto", vmin=0.5, vmax=1.5)
    for i, j in np.ndindex(shape):
        if np.isfinite(need[i, j]) or (i, j) in cones:
            high = f"{need_max[i, j]:.1f}" if (i, j) not in cones else "cones"
            median = f"{need[i, j]:.2f}" if np.isfinite(need[i, j]) else "cones"
            color = "w" if np.isfinite(need[i, j]) and need[i, j] < 1.0 else "k"
            ax[1].text(j, i, f"{median}\n({high})", ha="center", va="center", fontsize=7, color=color)
    ax[1].set_title(f"Largest fan thrust needed / limit ({f_max:g} N per fan):\nmedian over the run (max)")
    fig.colorbar(im, ax=ax[1], fraction=0.04, label="largest fan needed / limit (-)")
    im = ax[2].imshow(over_static, origin="lower", cmap="magma", aspect="auto", vmin=1.0, vmax=4.0)
    for i, j in np.ndindex(shape):
        if (i, j) in static_none:
            text = "static:\nnone holds"
        elif static_zero.get((i, j)):
            text = "static: 0\n(feet alone)"
        else:
            text = f"{over_static[i, j]:.2f}\n({total_static[i, j]:.2f})".replace("nan", "-")
        if (i, j) in cones:
            text += "\n+ cone-limited"
        color = "w" if np.isfinite(over_static[i, j]) and over_static[i, j] <= 2.5 else "k"
        ax[2].text(j, i, text, ha="center", va="center", fontsize=7, color=color)
    ax[2].set_title("Closed loop over the static minimum:\nlargest fan (median total thrust)")
    fig.colorbar(im, ax=ax[2], fraction=0.04, label="largest fan needed / static least (-)")
    for a in ax:
        a.title.set_fontsize(10)
        a.set_xticks(range(len(slopes)), [f"{s:g}" for s in slopes])
        a.set_yticks(range(len(mus)), [f"{m:g}" for m in mus])
        a.set_xlabel("slope (deg)")
        a.set_ylabel("mu")
    return fig
