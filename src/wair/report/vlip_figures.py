"""The paper's figures of a run (Figs. 3-8) as PNG files, the climb as an animated GIF, and the
figure of a sweep across slopes (``sweep_figure``), with the helpers of ``wair.report.figures``.

Frames: the log is in the slope frame (x along the slope, y normal to it). The world frame has X
horizontal and Z up, the slope frame rotated by the slope angle (rad) about the lateral axis:
X = x cos(slope) - y sin(slope), Z = x sin(slope) + y cos(slope); the COM is at y = y0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .figures import figure, save, step_marks

#: File names of :func:`write_figures`, in order.
FIGURES = (
    "fig3_snapshots.png",
    "fig3_climb.gif",
    "fig4_world_tracking.png",
    "fig5_cop_tracking.png",
    "fig6_forces.png",
    "fig7_friction_cone.png",
    "fig8_solver.png",
)

_BODY_LENGTH = 0.35  # m, drawn torso along the slope
_BODY_HEIGHT = 0.12  # m
_HIP_X = 0.15  # m, hips ahead and behind the COM along the body


def _named(title: str, label: str) -> str:
    """``title`` with the run's ``label`` (e.g. "HROM, hrom-mpc": the plant and controller) after it."""
    return f"{title} ({label})" if label else title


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


def fig3_snapshots(log: dict, scenario, params, path: Path, n_snap: int = 8, label: str = "") -> Path:
    slope, y0 = scenario.slope, params.vlip_height
    fig = figure(7.5, 6.0)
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
        ax.text(
            gx[0],
            gz[0],
            f"{log['t'][k]:.1f} s",
            fontsize=7,
            ha="left",
            va="top",
            rotation=scenario.slope_deg,
            rotation_mode="anchor",
            color="0.2",
        )
    ax.plot([], [], color="tab:red", label=f"thrust F at the COM (0.1 m = {0.1 / scale:.0f} N)")
    ax.plot([], [], color="tab:green", label="ground reaction at the COP")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(_named(f"Fig. 3: VLIP climbing a {scenario.slope_deg:g} deg slope, snapshots", label))
    return save(fig, path)


def fig3_gif(
    log: dict, scenario, params, path: Path, frames: int = 50, dpi: int = 60, label: str = ""
) -> Path:
    from matplotlib.animation import PillowWriter

    slope, y0 = scenario.slope, params.vlip_height
    fig = figure(6.0, 5.0, layout=None)  # a fixed layout: no re-layout per frame
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.11, top=0.93)
    ax = _climb_axes(fig, log, slope, y0)
    robot = _Robot(ax, slope, y0, scenario.foot_spacing, _force_scale(log), "tab:blue")
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    ax.set_title(_named(f"VLIP on a {scenario.slope_deg:g} deg slope", label))
    duration = float(log["t"][-1] - log["t"][0]) or 1.0
    fps = max(1, round(frames / duration))  # about real time
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi):
        for k in np.linspace(0, len(log["t"]) - 1, frames).round().astype(int):
            robot.update(
                log["x"][k],
                log["x_cop"][k],
                (log["lambda_x"][k], log["lambda_y"][k]),
                (log["F_x"][k], log["F_y"][k]),
            )
            label.set_text(f"t = {log['t'][k]:.2f} s, xdot = {log['xdot'][k]:.2f} m/s")
            writer.grab_frame()
    return path


def fig4_world_tracking(log: dict, scenario, params, path: Path, label: str = "") -> Path:
    slope, y0 = scenario.slope, params.vlip_height
    t = log["t"]
    X, Z = _world(log["x"], np.full_like(t, y0), slope)
    Xr, Zr = _world(log["x_ref"], np.full_like(t, y0), slope)
    c, s = math.cos(slope), math.sin(slope)
    Vx, Vz, Vxr, Vzr = log["xdot"] * c, log["xdot"] * s, log["xdot_ref"] * c, log["xdot_ref"] * s
    fig = figure(9.0, 6.5)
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
        step_marks(ax, scenario.t_step, scenario.duration)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axs[1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(
        _named(f"Fig. 4: tracking of body position and velocity ({scenario.slope_deg:g} deg slope)", label)
    )
    return save(fig, path)


def fig5_cop_tracking(log: dict, scenario, params, path: Path, label: str = "") -> Path:
    t = log["t"]
    xi, xi_ref = log["x"] - log["x_cop"], log["x_ref"] - log["x_cop"]
    fig = figure(9.0, 5.5)
    axs = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    ax = axs[0]
    ax.plot(t, xi, label="x_com - x_cop")
    ax.plot(t, xi_ref, "--", alpha=0.7, label="x_ref - x_cop")
    for sgn in (-1, 1):
        ax.axhline(0.5 * sgn * scenario.stride, color="0.5", lw=0.8, ls=":")
    ax.axhline(0, color="0.3", lw=0.6)
    ax.set_ylabel("COM along the slope, COP frame (m)")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(
        f"COM relative to the COP (stride {scenario.stride:g} m, steps at +-{0.5 * scenario.stride:g} m)"
    )
    ax = axs[1]
    ax.plot(t, 1e3 * (xi - xi_ref), color="tab:red")
    ax.set_ylabel("error (mm)")
    ax.set_xlabel("time (s)")
    for ax in axs:
        step_marks(ax, scenario.t_step, scenario.duration)
        ax.grid(alpha=0.3)
    fig.suptitle(_named("Fig. 5: position tracking in the COP frame", label))
    return save(fig, path)


def fig6_forces(log: dict, scenario, params, path: Path, label: str = "") -> Path:
    """Ground reaction and thrust in the slope frame: with a ``label`` (an HROM run) the log's
    columns, which under hrom-mpc are the feet's and the fans' totals, not the eq. 10 forces."""
    t = log["t"]
    fig = figure(9.0, 6.0)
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
    source = "(the log's F_x, F_y)" if label else "from eq. 10"
    ax.set_title(f"thruster forces {source} ({scenario.slope_deg:g} deg slope)")
    for ax in axs:
        step_marks(ax, scenario.t_step, scenario.duration)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(_named("Fig. 6: ground reaction and thruster forces", label))
    return save(fig, path)


def fig7_friction_cone(log: dict, scenario, params, path: Path, label: str = "") -> Path:
    t, lx, ly = log["t"], log["lambda_x"], log["lambda_y"]
    mu = scenario.mu
    fig = figure(10.0, 4.5)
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
    ax.legend(fontsize=7, loc="upper left")
    ax = axs[1]
    ax.plot(t, np.abs(lx) / ly, label="|lambda_x| / lambda_y")
    ax.axhline(mu, color="tab:red", ls="--", lw=1, label=f"mu = {mu:g}")
    ax.set_ylim(0, max(mu * 1.25, float(np.max(np.abs(lx) / ly)) * 1.05))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("friction ratio (-)")
    ax.set_title("friction use over time")
    ax.legend(fontsize=8, loc="lower right")
    step_marks(ax, scenario.t_step, scenario.duration)
    for ax in axs:
        ax.grid(alpha=0.3)
    fig.suptitle(_named(f"Fig. 7: friction cone constraint satisfaction (mu = {mu:g})", label))
    return save(fig, path)


def fig8_solver(log: dict, scenario, params, path: Path, label: str = "") -> Path:
    t, us, it = log["t"], log["solve_us"], log["iterations"]
    fig = figure(10.0, 6.0)
    gs = fig.add_gridspec(2, 2, width_ratios=(2.2, 1))
    ax = fig.add_subplot(gs[0, 0])
    ax.semilogy(t, us, lw=0.7)
    relin = log["relinearised"].astype(bool)
    ax.semilogy(t[relin], us[relin], "o", ms=3, mfc="none", color="tab:red", label="re-linearised step")
    med, p99 = float(np.median(us)), float(np.percentile(us, 99))
    ax.axhline(med, color="k", ls="--", lw=0.8, label=f"median {med:.1f} us")
    ax.axhline(p99, color="tab:purple", ls=":", lw=0.8, label=f"p99 {p99:.1f} us")
    ax.set_ylabel("MPC step time (us)")
    ax.set_title(
        f"whole MPC step (QP update, ProxSuite solve, u_0), horizon {scenario.horizon}, dt {scenario.dt:g} s"
    )
    ax.legend(fontsize=8, loc="upper right")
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
        step_marks(a, scenario.t_step, scenario.duration)
    fig.suptitle(_named("Fig. 8: solve times and iterations", label))
    return save(fig, path)


_WRITERS = {
    "fig3_snapshots.png": fig3_snapshots,
    "fig3_climb.gif": fig3_gif,
    "fig4_world_tracking.png": fig4_world_tracking,
    "fig5_cop_tracking.png": fig5_cop_tracking,
    "fig6_forces.png": fig6_forces,
    "fig7_friction_cone.png": fig7_friction_cone,
    "fig8_solver.png": fig8_solver,
}


def write_figures(
    log: dict,
    scenario,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    label: str = "",
) -> list[Path]:
    """Write ``FIGURES`` of a run's ``log`` (the columns of ``wair.sim.schema.LOG_COLUMNS``, of
    either plant) and its ``scenario`` into ``out_dir``; their paths. ``label`` (e.g. "HROM,
    hrom-mpc") names the run in every title."""
    out_dir = Path(out_dir)
    params = scenario.husky_params()
    paths = []
    for i, name in enumerate(FIGURES):
        paths.append(_WRITERS[name](log, scenario, params, out_dir / name, label=label))
        if progress is not None:
            progress(i + 1, len(FIGURES))
    return paths


def sweep_figure(rows: list[dict], path: str | Path, title: str = "") -> Path:
    """Thrust needed, tracking error, cone margin and solve time against slope, one line per mu."""
    path = Path(path)
    fig = figure(10.0, 7.0)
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
        ax.legend(fontsize=7)
    for ax in axs[1]:
        ax.set_xlabel("slope (deg)")
    fig.suptitle(title or "Sweep over the slope")
    return save(fig, path)
