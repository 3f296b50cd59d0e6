"""MuJoCo's own render of a MuJoCo run, offscreen: ``mujoco_render.gif`` from the run's log.

The engine draws each frame from the logged pose of the torso (``p_*``, ``roll``, ``pitch``,
``yaw``) and the engine's logged joints (``phi_*``, ``gamma_*``, ``l_*`` less ``foot_radius``), on
the same model (``wair.sim.mujoco_model.mjcf``), at ``FPS`` frames per second of simulated time,
with a camera beside the slope following the torso, the time and a scale bar (at the torso's
distance from the camera) on each frame. Offscreen rendering needs an OpenGL context
without a display: EGL (Mesa's software rasteriser, Debian packages ``libegl1``, ``libegl-mesa0``,
``libgl1-mesa-dri``, which ``make sim`` installs when it may), or OSMesa. MuJoCo picks its backend
once, from ``MUJOCO_GL``, when it is first imported, and a missing backend fails there, so the
render runs in a child process (``python -m wair.report.render OUT_DIR``, ``MUJOCO_GL=egl``
unless set): a machine that cannot draw costs the run one line, never the run
(``render_run``).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..geometry import rotation_zyx
from ..params import LEGS
from .files import read_log

#: Frames per second of simulated time, frame size (pixels) and how long the child may take (s).
FPS, WIDTH, HEIGHT, TIMEOUT_S = 15, 320, 240, 600
NAME = "mujoco_render.gif"


def qpos_rows(log: dict, foot_radius: float, to_quaternion) -> np.ndarray:
    """(rows, 19) engine positions of the log's rows: torso position, its quaternion (w, x, y, z;
    ``to_quaternion(q, R)``, MuJoCo's ``mju_mat2Quat``) of the logged ZYX angles, then each leg's
    [phi, gamma, slide] (slide = l - foot_radius)."""
    n = len(log["t"])
    out = np.empty((n, 19))
    out[:, :3] = np.column_stack([log["p_x"], log["p_y"], log["p_z"]])
    for k in range(n):
        r = rotation_zyx(np.array([log["roll"][k], log["pitch"][k], log["yaw"][k]]))
        to_quaternion(out[k, 3:7], r.ravel())
    for i, leg in enumerate(LEGS):
        out[:, 7 + 3 * i : 10 + 3 * i] = np.column_stack(
            [log[f"phi_{leg}"], log[f"gamma_{leg}"], log[f"l_{leg}"] - foot_radius]
        )
    return out


def visual(xml: str, l_min: float) -> str:
    """``xml`` (``mjcf``'s text) with what only the eye needs: a light, colours, and each leg's two
    tubes as capsules of no mass and no contact (``inertiafromgeom`` is off: nothing else moves)."""
    look = 'contype="0" conaffinity="0" mass="0"'
    xml = xml.replace(
        "<worldbody>", '<worldbody>\n    <light directional="true" pos="0 0 3" dir="0.3 0.3 -1"/>', 1
    )
    xml = xml.replace('<geom name="slope"', '<geom name="slope" rgba="0.55 0.6 0.5 1"', 1)
    xml = xml.replace('<geom name="torso"', '<geom name="torso" rgba="0.85 0.45 0.2 1"', 1)
    for leg in LEGS:
        for body, end in ((f"{leg}_thigh", -l_min), (f"{leg}_shank", l_min)):
            head = xml.index(f'<body name="{body}"')
            cut = xml.index(">", head) + 1
            tube = (
                f'<geom type="capsule" size="0.008" fromto="0 0 0 0 0 {end!r}" rgba="0.2 0.2 0.25 1" {look}/>'
            )
            xml = xml[:cut] + tube + xml[cut:]
    return xml


def render(out_dir: Path) -> Path:
    """Draw ``NAME`` in ``out_dir`` from its ``log.csv`` and ``summary.json`` (this process must
    be able to render: see the module docstring)."""
    import mujoco
    from PIL import Image

    from ..sim.mujoco_model import mjcf
    from ..sim.scenario import Scenario

    inputs = json.loads((out_dir / "summary.json").read_text())["inputs"]
    scenario = Scenario(**{f.name: inputs[f.name] for f in fields(Scenario) if f.name in inputs})
    params = scenario.husky_params()
    xml = mjcf(params, scenario.slope, scenario.mu, scenario.dt / scenario.substeps)
    model = mujoco.MjModel.from_xml_string(visual(xml, params.leg_length_min))
    data = mujoco.MjData(model)
    log = read_log(out_dir / "log.csv")
    rows = qpos_rows(log, params.foot_radius, mujoco.mju_mat2Quat)
    every = max(1, round(1.0 / (FPS * scenario.dt)))
    camera = mujoco.MjvCamera()
    camera.type, camera.distance, camera.azimuth, camera.elevation = (
        mujoco.mjtCamera.mjCAMERA_FREE,
        1.6,
        90.0,
        -15.0,
    )
    frames = []
    metres = HEIGHT / (2.0 * camera.distance * math.tan(math.radians(model.vis.global_.fovy) / 2.0))
    with mujoco.Renderer(model, HEIGHT, WIDTH) as renderer:
        for k in range(0, len(rows), every):
            data.qpos[:] = rows[k]
            mujoco.mj_forward(model, data)
            camera.lookat[:] = rows[k, :3]
            renderer.update_scene(data, camera)
            frames.append(stamp(Image.fromarray(renderer.render()), float(log["t"][k]), metres))
    path = out_dir / NAME
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=round(1000 / FPS), loop=0)
    return path


def stamp(frame, t: float, px_per_m: float, bar: float = 0.2):
    """``frame`` (a PIL image) with the time ``t`` (s) and a scale bar of ``bar`` m at the torso's
    distance from the camera (``px_per_m`` pixels a metre there) at its top left, on a light band."""
    from PIL import ImageDraw

    draw = ImageDraw.Draw(frame)
    x1 = 8 + bar * px_per_m
    draw.rectangle([0, 0, max(x1 + 110, 120), 34], fill=(235, 235, 235))
    draw.text((6, 4), f"t = {t:5.2f} s", fill=(20, 20, 20))
    draw.line([(8, 24), (x1, 24)], fill=(20, 20, 20), width=2)
    for x in (8, x1):
        draw.line([(x, 20), (x, 28)], fill=(20, 20, 20))
    draw.text((x1 + 6, 24), f"{bar:g} m at the torso", fill=(20, 20, 20), anchor="lm")
    return frame


def render_run(out_dir: str | Path) -> tuple[Path | None, str]:
    """(the render's path, "") of the run in ``out_dir``, drawn by a child process; (None, why)
    when this machine cannot draw offscreen (the child's last line)."""
    env = {**os.environ}
    env.setdefault("MUJOCO_GL", "egl")
    args = [sys.executable, "-m", "wair.report.render", str(out_dir)]
    try:
        done = subprocess.run(args, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return None, f"the offscreen render took more than {TIMEOUT_S} s"
    if done.returncode == 0 and (Path(out_dir) / NAME).exists():
        return Path(out_dir) / NAME, ""
    lines = [line for line in (done.stderr or "").strip().splitlines() if line.strip()]
    return None, lines[-1] if lines else f"the renderer exited with status {done.returncode}"


def main(argv: list[str] | None = None) -> int:
    """The child: render ``argv[0]``; 0, or 1 with the reason on stderr's last line."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        render(Path(argv[0]))
    except Exception as e:  # noqa: BLE001 (any failure to draw is reported in one line)
        print(f"{type(e).__name__}: {e}".replace("\n", " "), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
