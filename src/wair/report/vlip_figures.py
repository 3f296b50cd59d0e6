"""The paper's figures of a run (Figs. 3-8), the climb as an animated GIF, and the figure of a
sweep across slopes (``sweep_figure``), with the helpers of ``wair.report.figures``.

Each figure function draws one matplotlib ``Figure`` and returns it; ``write_figures`` saves them
in the format asked for (``wair.report.figures.FigureFormat``: PNG, SVG or PDF) and writes the
animation, which is GIF in every format. The figures of another plant's run (the HROM's, MuJoCo's)
are drawn from its COM and centre of pressure, and their titles name that plant and its controller.

Frames: the log is in the slope frame (x along the slope, y normal to it). The world frame has X
horizontal and Z up, the slope frame rotated by the slope angle (rad) about the lateral axis:
X = x cos(slope) - y sin(slope), Z = x sin(slope) + y cos(slope); the COM is at y = y0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from .figures import PNG, FigureFormat, figure, figure_legend, legend, step_marks

#: File names of :func:`write_figures`, in order, in the default format (PNG; ``FigureFormat.names``
#: gives them in another). The animation is GIF in every format.
FIGURES = (
    "fig3_snapshots.png",
    "fig3_climb.gif",
    "fig4_world_tracking.png",
    "fig5_cop_tracking.png",
    "fig6_forces.png",
    "fig7_friction_cone.png",
    "fig8_solver.png",
)
ANIMATION = "fig3_climb.gif"
#: Most frames a second of simulated time in ``ANIMATION``.
GIF_FPS = 20

_BODY_LENGTH = 0.35  # m, drawn torso along the slope
_BODY_HEIGHT = 0.12  # m
_HIP_X = 0.15  # m, hips ahead and behind the COM along the body


def _named(title: str, plant: str, controller: str) -> str:
    """``title`` with the run's plant and controller after it (e.g. "(HROM, hrom-mpc)"), where the
    run is not the VLIP's own (a ``controller`` is named)."""
    return f"{title} ({plant}, {controller})" if controller else title


def _climber(scenario, plant: str, controller: str, what: str = "") -> str:
    """The title of Fig. 3 (``what``: e.g. ", snapshots"): the VLIP climbing or, for another plant's
    run, that plant with its controller, its COM and COP drawn as the VLIP (a second line)."""
    climbs = f"climbing a {scenario.slope_deg:g} deg slope{what}"
    if not controller:
        return f"{plant} {climbs}"
    return f"{plant} ({controller} controller) {climbs}\nits COM and COP drawn as the VLIP"


def _world(x: np.ndarray, y: np.ndarray, slope: float) -> tuple[np.ndarray, np.ndarray]:
    """World (X, Z) of slope-frame points (x along, y normal), m."""
    c, s = math.cos(slope), math.sin(slope)
    return x * c - y * s, x * s + y * c


class _Robot:
    """Artists of one drawing of the VLIP robot on the slope (world frame)."""

    def __init__(self, ax, slope: float, y0: float, spacing: float, force_scale: float, color, lw=1.5, a=1.0):
        self.ax, self.slope, self.y0, self.spacing, self.scale = ax, slope, y0, spacing, force_scale
        kw = {"color": color, "alpha": a}
        (self.body,) = ax.plot([], [], lw=lw, **kw)
        (self.legs,) = ax.plot([], [], lw=lw * 0.8, **kw)
        (self.feet,) = ax.plot([], [], "v", ms=5, **kw)
        (self.com,) = ax.plot([], [], "o", ms=4, **kw)
        self.thrust = ax.annotate(
            "", (0, 0), (0, 0), arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": lw}
        )
        self.grf = ax.annotate(
            "", (0, 0), (0, 0), arrowprops={"arrowstyle": "->", "color": "tab:green", "lw": lw}
        )
        self.thrust.set_alpha(a)
        self.grf.set_alpha(a)

    def update(self, x: float, x_cop: float, lam: tuple[float, float], f: tuple[float, float]) -> None:
        al, y0 = self.slope, self.y0
        hl, hh = 0.5 * _BODY_LENGTH, 0.5 * _BODY_HEIGHT
        bx = np.array([x - hl, x + hl, x + hl, x - hl, x - hl])
        by = np.array([y0 - hh, y0 - hh, y0 + hh, y0 + hh, y0 - hh])
        self.body.set_data(*_world(bx, by, al))
        feet = np.array([x_cop - 0.5 * self.spacing, x_cop + 0.5 * self.spacing])
        hips = np.array([x - _HIP_X, x + _HIP_X])
        lx = np.array([hips[0], feet[0], np.nan, hips[1], feet[1]])
        ly = np.array([y0 - hh, 0.0, np.nan, y0 - hh, 0.0])
        self.legs.set_data(*_world(lx, ly, al))
        self.feet.set_data(*_world(feet, np.zeros(2), al))
        cx, cz = _world(np.array([x]), np.array([y0]), al)
        self.com.set_data(cx, cz)
        # Thrust on the COM and ground reaction at the COP, slope frame -> world, scaled to m.
        # Ground reaction on the robot: -lambda_x along the slope (eq. 10 signs), +lambda_y normal.
        fx, fz = _world(np.array([f[0]]), np.array([f[1]]), al)
        self.thrust.xy = (cx[0] + self.scale * fx[0], cz[0] + self.scale * fz[0])
        self.thrust.set_position((cx[0], cz[0]))
        px, pz = _world(np.array([x_cop]), np.zeros(1), al)
        gx, gz = _world(np.array([-lam[0]]), np.array([lam[1]]), al)
        self.grf.xy = (px[0] + self.scale * gx[0], pz[0] + self.scale * gz[0])
        self.grf.set_position((px[0], pz[0]))


def _climb_axes(fig, log: dict, slope: float, y0: float, margin: float = 0.45):
    ax = fig.add_subplot()
    x = log["x"]
    lo, hi = (
        float(min(x.min(), log["x_cop"].min())) - margin,
        float(max(x.max(), log["x_cop"].max())) + margin,
    )
    sx, sz = _world(np.array([lo, hi]), np.zeros(2), slope)
    ax.fill_between(sx, sz, sz.min() - 0.3, color="0.85", zorder=0)
    ax.plot(sx, sz, color="0.3", lw=1.2)
    rx, rz = _world(log["x_ref"], np.full_like(log["x_ref"], y0), slope)
    ax.plot(rx, rz, color="0.5", lw=0.8, ls="--", label="reference (COM)")
    ax.set_aspect("equal")
    ax.set_xlabel("world X, horizontal (m)")
    ax.set_ylabel("world Z, up (m)")
    ax.set_ylim(sz.min() - 0.1, sz.max() + y0 + 0.4)
    ax.set_xlim(sx.min() - 0.1, sx.max() + 0.3)
    return ax


def _force_scale(log: dict) -> float:
    biggest = max(
        float(np.max(np.hypot(log["F_x"], log["F_y"]))), float(np.max(np.abs(log["lambda_y"]))), 1.0
    )
    return 0.35 / biggest  # m per N: the largest force is drawn 0.35 m long


def fig3_snapshots(log: dict, scenario, params, plant: str = "VLIP", controller: str = "", n_snap: int = 8):
    """Fig. 3: ``n_snap`` drawings of the robot along the run, the thrust at the COM and the ground
    reaction at the COP to the scale the legend gives."""
    slope, y0 = scenario.slope, params.vlip_height
    fig = figure(7.5, 6.6)
    ax = _climb_axes(fig, log, slope, y0)
    scale = _force_scale(log)
    idx = np.linspace(0, len(log["t"]) - 1, n_snap).round().astype(int)
    cmap = __import__("matplotlib").colormaps["viridis"]
    for j, k in enumerate(idx):
        frac = j / max(1, n_snap - 1)
        robot = _Robot(
            ax, slope, y0, scenario.foot_spacing, scale, cmap(0.1 + 0.8 * frac), lw=1.3, a=0.45 + 0.55 * frac
        )
        robot.update(
            log["x"][k],
            log["x_cop"][k],
            (log["lambda_x"][k], log["lambda_y"][k]),
            (log["F_x"][k], log["F_y"][k]),
        )
        gx, gz = _world(np.array([log["x"][k]]), np.array([-0.07]), slope)  # just inside the ground
        stamp = {"fontsize": 7, "ha": "left", "va": "top", "rotation_mode": "anchor", "color": "0.2"}
        ax.text(gx[0], gz[0], f"{log['t'][k]:.1f} s", rotation=scenario.slope_deg, **stamp)
    ax.plot([], [], color="tab:red", label=f"thrust F at the COM (0.1 m = {0.1 / scale:.0f} N)")
    ax.plot([], [], color="tab:green", label="ground reaction at the COP")
    figure_legend(fig, [ax], ncol=3)
    ax.set_title("Fig. 3: " + _climber(scenario, plant, controller, ", snapshots"), fontsize=10)
    return fig


def fig3_gif(
    log: dict, scenario, params, path: Path, plant: str = "VLIP", controller: str = "", frames: int = 50
) -> Path:
    """The climb as a GIF (GIF whatever the figures' format; 360 x 300 pixels) on world axes in
    metres, with the time, the speed and the forces' scale in each frame: up to ``frames`` frames,
    at most ``GIF_FPS`` a second of simulated time, played in about real time."""
    from matplotlib.animation import PillowWriter

    slope, y0 = scenario.slope, params.vlip_height
    fig = figure(6.0, 5.0, layout=None)  # a fixed layout: no re-layout per frame
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.11, top=0.9)
    ax = _climb_axes(fig, log, slope, y0)
    scale = _force_scale(log)
    robot = _Robot(ax, slope, y0, scenario.foot_spacing, scale, "tab:blue")
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=8)
    forces = f"red: thrust, green: ground reaction (0.1 m = {0.1 / scale:.0f} N)"
    ax.set_title(_climber(scenario, plant, controller), fontsize=9)
    duration = float(log["t"][-1] - log["t"][0])
    count = max(2, min(frames, round(duration * GIF_FPS) + 1))
    writer = PillowWriter(fps=(count - 1) / duration if duration > 0 else GIF_FPS)  # about real time
    with writer.saving(fig, str(path), 60):
        for k in np.linspace(0, len(log["t"]) - 1, count).round().astype(int):
            robot.update(
                log["x"][k],
                log["x_cop"][k],
                (log["lambda_x"][k], log["lambda_y"][k]),
                (log["F_x"][k], log["F_y"][k]),
            )
            stamp.set_text(f"t = {log['t'][k]:.2f} s, xdot = {log['xdot'][k]:.2f} m/s\n{forces}")
            writer.grab_frame()
    return path


def fig4_world_tracking(log: dict, scenario, params, plant: str = "VLIP", controller: str = ""):
    """Fig. 4: the COM's position and velocity in the world frame against the reference, and the errors."""
    slope, y0 = scenario.slope, params.vlip_height
    t = log["t"]
    X, Z = _world(log["x"], np.full_like(t, y0), slope)
    Xr, Zr = _world(log["x_ref"], np.full_like(t, y0), slope)
    c, s = math.cos(slope), math.sin(slope)
    Vx, Vz, Vxr, Vzr = log["xdot"] * c, log["xdot"] * s, log["xdot_ref"] * c, log["xdot_ref"] * s
    fig = figure(11.0, 6.5)
    axs = fig.subplots(2, 2, sharex=True)
    ax = axs[0, 0]
    ax.plot(t, X, label="X")
    ax.plot(t, Xr, "--", color="tab:blue", alpha=0.6, label="X ref")
    ax.plot(t, Z, label="Z")
    ax.plot(t, Zr, "--", color="tab:orange", alpha=0.6, label="Z ref")
    ax.set_ylabel("COM position (m)")
    ax.set_title("position, world frame")
    ax = axs[1, 0]
    ax.plot(t, 1e3 * (X - Xr), label="X - X ref")
    ax.plot(t, 1e3 * (Z - Zr), label="Z - Z ref")
    ax.set_ylabel("position error (mm)")
    ax = axs[0, 1]
    ax.plot(t, Vx, label="Xdot")
    ax.plot(t, Vxr, "--", color="tab:blue", alpha=0.6, label="Xdot ref")
    ax.plot(t, Vz, label="Zdot")
    ax.plot(t, Vzr, "--", color="tab:orange", alpha=0.6, label="Zdot ref")
    ax.set_ylabel("COM velocity (m/s)")
    ax.set_title("velocity, world frame")
    ax = axs[1, 1]
    ax.plot(t, 1e3 * (Vx - Vxr), label="Xdot - ref")
    ax.plot(t, 1e3 * (Vz - Vzr), label="Zdot - ref")
    ax.set_ylabel("velocity error (mm/s)")
    for ax in axs.flat:
        step_marks(ax, scenario.step_time, scenario.duration)
        ax.grid(alpha=0.3)
        legend(ax, fontsize=8)
    for ax in axs[1]:
        ax.set_xlabel("time (s)")
    title = f"Fig. 4: tracking of body position and velocity ({scenario.slope_deg:g} deg slope)"
    fig.suptitle(_named(title, plant, controller))
    return fig


def fig5_cop_tracking(log: dict, scenario, params, plant: str = "VLIP", controller: str = ""):
    """Fig. 5: the COM along the slope relative to the COP, against the reference, and the error."""
    t = log["t"]
    xi, xi_ref = log["x"] - log["x_cop"], log["x_ref"] - log["x_cop"]
    fig = figure(10.5, 5.5)
    axs = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    ax = axs[0]
    ax.plot(t, xi, label="x_com - x_cop")
    ax.plot(t, xi_ref, "--", alpha=0.7, label="x_ref - x_cop")
    for sgn in (-1, 1):
        ax.axhline(
            0.5 * sgn * scenario.stride,
            color="0.5",
            lw=0.8,
            ls=":",
            label="_steps" if sgn < 0 else "steps at +-stride / 2",
        )
    ax.axhline(0, color="0.3", lw=0.6)
    ax.set_ylabel("COM along the slope, COP frame (m)")
    legend(ax, fontsize=8)
    ax.set_title(
        f"COM relative to the COP (stride {scenario.stride:g} m, steps at +-{0.5 * scenario.stride:g} m)"
    )
    ax = axs[1]
    ax.plot(t, 1e3 * (xi - xi_ref), color="tab:red", label="x_com - x_ref")
    ax.set_ylabel("error (mm)")
    ax.set_xlabel("time (s)")
    legend(ax, fontsize=8)
    for ax in axs:
        step_marks(ax, scenario.step_time, scenario.duration)
        ax.grid(alpha=0.3)
    fig.suptitle(_named("Fig. 5: position tracking in the COP frame", plant, controller))
    return fig


def fig6_forces(log: dict, scenario, params, plant: str = "VLIP", controller: str = ""):
    """Fig. 6: ground reaction and thrust in the slope frame: for another plant's run the log's
    columns, which under hrom-mpc are the feet's and the fans' totals, not the eq. 10 forces."""
    t = log["t"]
    fig = figure(10.5, 6.0)
    axs = fig.subplots(2, 1, sharex=True)
    ax = axs[0]
    ax.plot(t, log["lambda_x"], label="lambda_x (tangential)")
    ax.plot(t, log["lambda_y"], label="lambda_y (normal)")
    ax.axhline(
        scenario.lambda_min, color="tab:orange", ls=":", lw=1, label=f"lambda_min = {scenario.lambda_min:g} N"
    )
    ax.set_ylabel("ground reaction force (N)")
    ax.set_title("optimal ground reaction forces (MPC), slope frame")
    ax = axs[1]
    cap = 4.0 * params.thruster_max_thrust
    ax.plot(t, log["F_x"], label="F_x (along the slope)")
    ax.plot(t, log["F_y"], label="F_y (normal to the slope)")
    ax.plot(t, np.hypot(log["F_x"], log["F_y"]), color="k", lw=1, label="|F|")
    ax.axhline(cap, color="tab:red", ls=":", lw=1, label=f"4 thrusters x {params.thruster_max_thrust:g} N")
    ax.set_ylabel("thruster force (N)")
    ax.set_xlabel("time (s)")
    source = "(the log's F_x, F_y)" if controller else "from eq. 10"
    ax.set_title(f"thruster forces {source} ({scenario.slope_deg:g} deg slope)")
    for ax in axs:
        step_marks(ax, scenario.step_time, scenario.duration)
        ax.grid(alpha=0.3)
        legend(ax, fontsize=8)
    fig.suptitle(_named("Fig. 6: ground reaction and thruster forces", plant, controller))
    return fig


def fig7_friction_cone(log: dict, scenario, params, plant: str = "VLIP", controller: str = ""):
    """Fig. 7: the ground reaction in its friction cone (coloured by time) and the friction used."""
    t, lx, ly = log["t"], log["lambda_x"], log["lambda_y"]
    mu = scenario.mu
    fig = figure(10.0, 5.0)
    axs = fig.subplots(1, 2, width_ratios=(1, 1.6))
    ax = axs[0]
    top = float(ly.max()) * 1.1 + 1
    ax.fill_betweenx(
        [0, top],
        [0, -mu * top],
        [0, mu * top],
        color="tab:green",
        alpha=0.12,
        label="cone |lambda_x| <= mu lambda_y",
    )
    ax.plot([0, -mu * top], [0, top], color="tab:green", lw=1)
    ax.plot([0, mu * top], [0, top], color="tab:green", lw=1)
    ax.axhline(scenario.lambda_min, color="tab:orange", ls=":", lw=1, label="lambda_min")
    sc = ax.scatter(lx, ly, s=6, c=t, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label="time (s)", shrink=0.8)
    ax.set_xlabel("lambda_x (N)")
    ax.set_ylabel("lambda_y (N)")
    ax.set_ylim(0, top)
    ax.set_title(f"forces in the cone, mu = {mu:g}")
    ax = axs[1]
    ax.plot(t, np.abs(lx) / ly, label="|lambda_x| / lambda_y")
    ax.axhline(mu, color="tab:red", ls="--", lw=1, label=f"mu = {mu:g}")
    ax.set_ylim(0, max(mu * 1.25, float(np.max(np.abs(lx) / ly)) * 1.05))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("friction ratio (-)")
    ax.set_title("friction use over time")
    step_marks(ax, scenario.step_time, scenario.duration)
    for ax in axs:
        ax.grid(alpha=0.3)
    figure_legend(fig, axs, ncol=4)
    fig.suptitle(_named(f"Fig. 7: friction cone constraint satisfaction (mu = {mu:g})", plant, controller))
    return fig


def fig8_solver(log: dict, scenario, params, plant: str = "VLIP", controller: str = ""):
    """Fig. 8: the MPC's step time and iterations over the run, and the distribution of step times."""
    t, us, it = log["t"], log["solve_us"], log["iterations"]
    fig = figure(10.0, 6.4)
    gs = fig.add_gridspec(2, 2, width_ratios=(2.2, 1))
    ax = fig.add_subplot(gs[0, 0])
    ax.semilogy(t, us, lw=0.7)
    relin = log["relinearised"].astype(bool)
    if relin.all():  # no mark on every point: the legend says so
        ax.plot([], [], " ", label="every step re-linearised")
    else:
        ax.semilogy(t[relin], us[relin], "o", ms=3, mfc="none", color="tab:red", label="re-linearised step")
    med, p99 = float(np.median(us)), float(np.percentile(us, 99))
    ax.axhline(med, color="k", ls="--", lw=0.8, label=f"median {med:.1f} us")
    ax.axhline(p99, color="tab:purple", ls=":", lw=0.8, label=f"p99 {p99:.1f} us")
    ax.set_ylabel("MPC step time (us)")
    ax.set_title(
        f"whole MPC step (QP update, ProxSuite solve, u_0), horizon {scenario.horizon}, dt {scenario.dt:g} s",
        fontsize=10,
    )
    ax2 = fig.add_subplot(gs[1, 0], sharex=ax)
    ax2.step(t, it, where="post", lw=0.8)
    ax2.set_ylabel("ProxSuite iterations (-)")
    ax2.set_xlabel("time (s)")
    ax2.set_ylim(0, max(10, int(it.max()) + 1))
    ax3 = fig.add_subplot(gs[:, 1])
    hi = float(np.percentile(us, 99.5))
    ax3.hist(us[us <= hi], bins=40, color="tab:blue", alpha=0.8)
    ax3.axvline(med, color="k", ls="--", lw=0.8)
    ax3.axvline(p99, color="tab:purple", ls=":", lw=0.8)
    ax3.set_xlabel("MPC step time (us)")
    ax3.set_ylabel("steps (-)")
    ax3.set_title(
        f"distribution to p99.5\nmean {float(np.mean(us)):.1f} us, max {float(np.max(us)):.0f} us",
        fontsize=10,
    )
    for a in (ax, ax2, ax3):
        a.grid(alpha=0.3)
    for a in (ax, ax2):
        step_marks(a, scenario.step_time, scenario.duration)
    figure_legend(fig, [ax], ncol=3)
    fig.suptitle(_named("Fig. 8: solve times and iterations", plant, controller))
    return fig


#: The static figures of ``FIGURES`` (default file name -> its drawing function).
DRAWINGS = {
    "fig3_snapshots.png": fig3_snapshots,
    "fig4_world_tracking.png": fig4_world_tracking,
    "fig5_cop_tracking.png": fig5_cop_tracking,
    "fig6_forces.png": fig6_forces,
    "fig7_friction_cone.png": fig7_friction_cone,
    "fig8_solver.png": fig8_solver,
}


def drawings(log: dict, scenario, plant: str = "VLIP", controller: str = "") -> dict[str, Callable]:
    """The static figures of a run's ``log`` (the columns of ``wair.sim.schema.LOG_COLUMNS``, of
    any plant): default file name -> a call drawing its ``Figure``. ``plant`` and ``controller``
    (e.g. "HROM", "hrom-mpc"; no controller: the VLIP's own run) name the run in every title."""
    params = scenario.husky_params()
    return {name: partial(draw, log, scenario, params, plant, controller) for name, draw in DRAWINGS.items()}


def write_figures(
    log: dict,
    scenario,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    plant: str = "VLIP",
    controller: str = "",
    style: FigureFormat = PNG,
) -> list[Path]:
    """Write ``FIGURES`` of a run's ``log`` and ``scenario`` (``drawings``) into ``out_dir`` in
    ``style``'s format (the animation as GIF); the paths written, in order."""
    out_dir, draw = Path(out_dir), drawings(log, scenario, plant, controller)
    paths = []
    for i, name in enumerate(FIGURES):
        if name == ANIMATION:
            paths.append(fig3_gif(log, scenario, scenario.husky_params(), out_dir / name, plant, controller))
        else:
            paths.append(style.save(draw[name](), out_dir / name))
        if progress is not None:
            progress(i + 1, len(FIGURES))
    return paths


def sweep_figure(rows: list[dict], title: str = ""):
    """Thrust needed, tracking error, cone margin and solve time against slope, one line per mu
    (rows of ``wair.report.outputs.TABLE_COLUMNS``); the ``Figure``."""
    fig = figure(13.0, 7.0)
    axs = fig.subplots(2, 2, sharex=True)
    mus = sorted({r["mu"] for r in rows})
    for mu in mus:
        rs = sorted((r for r in rows if r["mu"] == mu), key=lambda r: r["slope_deg"])
        s = np.array([r["slope_deg"] for r in rs])
        lab = f"mu = {mu:g}"
        c = f"C{mus.index(mu)}"

        def col(key, scale=1.0, rs=rs):
            return [scale * r[key] for r in rs]

        axs[0, 0].plot(s, col("thrust_max_total_N"), "o-", color=c, label=f"|F| max, {lab}")
        axs[0, 0].plot(s, col("thrust_max_along_N"), "^:", color=c, ms=4, label=f"|F_x| max, {lab}")
        axs[0, 0].plot(
            s, col("thrust_max_normal_N"), "v:", color=c, ms=4, alpha=0.6, label=f"|F_y| max, {lab}"
        )
        axs[0, 1].plot(s, col("position_rmse_m", 1e3), "o-", color=c, label=f"position (mm), {lab}")
        axs[0, 1].plot(
            s, col("velocity_rmse_mps", 1e3), "s--", color=c, ms=4, label=f"velocity (mm/s), {lab}"
        )
        axs[1, 0].plot(
            s, [mu - v for v in col("cone_max_ratio")], "o-", color=c, label=f"mu - max ratio, {lab}"
        )
        if all(r.get("cone_mean_ratio") is not None for r in rs):
            mean = [mu - v for v in col("cone_mean_ratio")]
            axs[1, 0].plot(s, mean, "s--", color=c, ms=4, label=f"mu - mean ratio, {lab}")
        axs[1, 1].plot(s, col("solve_median_us"), "o-", color=c, label=f"median, {lab}")
        axs[1, 1].plot(s, col("solve_p99_us"), "s--", color=c, ms=4, label=f"p99, {lab}")
    if rows:
        cap = rows[0].get("thrust_capacity_N")
        if cap:
            axs[0, 0].axhline(cap, color="tab:red", ls=":", lw=1, label="thruster capacity")
    axs[0, 0].set_ylabel("thrust needed (N)")
    axs[0, 1].set_ylabel("tracking RMSE (mm, mm/s)")
    axs[1, 0].set_ylabel("cone margin, mu - |lambda_x| / lambda_y (-)")
    axs[1, 0].axhline(0, color="k", lw=0.6)
    axs[1, 1].set_ylabel("MPC step time (us)")
    for ax in axs.flat:
        ax.grid(alpha=0.3)
        legend(ax)
    for ax in axs[1]:
        ax.set_xlabel("slope (deg)")
    fig.suptitle(title or "Sweep over the slope")
    return fig
