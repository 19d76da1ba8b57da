"""Offscreen PNG frames of a MuJoCo model, rendered in a subprocess (EGL, falling back to OSMesa).

MuJoCo reads ``MUJOCO_GL`` once, at import, and with no usable GL platform a headless render is
a fatal error (docs/design.md §7). So frames are never rendered in the simulating process: the
model is saved as MJB, the recorded qpos go to a file, and ``_render_worker.py`` renders them
with ``MUJOCO_GL`` set to each backend in turn. Without GL libraries this raises
:class:`RenderError` naming the Debian packages to install; the run itself is unaffected.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from cdtsqp.errors import CdtsqpError

BACKENDS = ("egl", "osmesa")
# Debian (12) packages that provide each MuJoCo offscreen backend on a CPU-only box.
DEBIAN_PACKAGES = {"egl": "libegl1 libegl-mesa0 libgl1-mesa-dri", "osmesa": "libosmesa6"}
_WORKER = Path(__file__).with_name("_render_worker.py")


class RenderError(CdtsqpError):
    """No offscreen GL context could be made, or rendering failed (the simulation is unaffected)."""


class RenderResult(NamedTuple):
    paths: list[Path]  # one PNG per frame, in order
    backend: str  # the MUJOCO_GL value that worked


def default_backends() -> tuple[str, ...]:
    """The backends to try: ``$MUJOCO_GL`` first when it names one, then EGL, then OSMesa."""
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    return tuple(dict.fromkeys(([env] if env in BACKENDS else []) + list(BACKENDS)))


def render_frames(
    model,
    qpos: np.ndarray,
    out_dir: str | Path,
    width: int = 640,
    height: int = 480,
    prefix: str = "frame_",
    backends: Sequence[str] | None = None,
    azimuth: float = 150.0,  # [deg] 180 looks along -x, at the robot's front
    elevation: float = -20.0,  # [deg]
    distance: float = 0.0,  # [m], 0 = from the model's extent
    lookat: Sequence[float] | None = None,  # [m] world point looked at; None = the robot's centre of mass
    timeout: float | None = None,  # [s], None = 60 s + 2 s per frame
) -> RenderResult:
    """Render one PNG per row of ``qpos`` (k, nq) of ``model`` (an ``MjModel``) into ``out_dir``."""
    import mujoco

    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    if qpos.shape[1] != model.nq:
        raise RenderError(f"render_frames: qpos rows must have nq={model.nq} entries, got {qpos.shape[1]}")
    backends = tuple(default_backends() if backends is None else backends)
    unknown = [b for b in backends if b not in BACKENDS]
    if unknown or not backends:
        raise RenderError(f"render_frames: backends must be among {BACKENDS}, got {backends}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timeout = 60.0 + 2.0 * len(qpos) if timeout is None else timeout
    failures = []
    with tempfile.TemporaryDirectory(prefix="cdtsqp_render_") as tmp:
        mjb, frames = Path(tmp, "model.mjb"), Path(tmp, "frames.npz")
        mujoco.mj_saveModel(model, str(mjb), None)
        np.savez(frames, qpos=qpos, width=width, height=height, prefix=prefix,
                 azimuth=azimuth, elevation=elevation, distance=distance,
                 lookat=np.full(3, np.nan) if lookat is None else np.asarray(lookat, dtype=float))
        for backend in backends:
            env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
            try:
                proc = subprocess.run(
                    [sys.executable, str(_WORKER), str(mjb), str(frames), str(out)],
                    env=env, capture_output=True, text=True, timeout=timeout,
                )
            except subprocess.TimeoutExpired:
                failures.append(f"{backend}: no answer within {timeout:.0f} s")
                continue
            reply = _last_json(proc.stdout)
            if proc.returncode == 0 and "paths" in reply:
                return RenderResult([Path(p) for p in reply["paths"]], backend)
            why = reply.get("error") or (proc.stderr.strip().splitlines() or ["no output"])[-1]
            failures.append(f"{backend}: {why} (exit {proc.returncode})")
    raise RenderError(
        "offscreen rendering needs an OpenGL backend for MuJoCo and none worked: "
        + "; ".join(failures)
        + ". Install one, e.g. on Debian: "
        + " or ".join(f"`apt-get install {DEBIAN_PACKAGES[b]}` ({b})" for b in BACKENDS)
        + ". The simulation results are not affected."
    )


def _last_json(stdout: str) -> dict:
    for line in reversed(stdout.strip().splitlines()):
        try:
            out = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(out, dict):
            return out
    return {}
