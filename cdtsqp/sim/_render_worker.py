"""Subprocess worker for offscreen MuJoCo frames (run by ``render.py``, not imported).

It runs in its own process because MuJoCo chooses its OpenGL platform from ``MUJOCO_GL`` when
it is first imported, and a missing or wrong GL library can end that process. Only mujoco,
numpy and Pillow are imported, so the worker needs no cdtsqp on the path.

argv: model.mjb frames.npz out_dir
frames.npz: qpos (k, nq), width, height, prefix, azimuth, elevation, distance (0 = automatic).
stdout, last line: JSON ``{"paths": [...], "renderer": ...}`` or ``{"error": ...}``;
exit 3 if no GL context could be made, 4 if rendering failed after that.
"""

import json
import sys


def main() -> int:
    mjb, frames_path, out_dir = sys.argv[1:4]
    try:
        import mujoco
        import numpy as np
        from PIL import Image

        frames = np.load(frames_path)
        width, height = int(frames["width"]), int(frames["height"])
        m = mujoco.MjModel.from_binary_path(mjb)
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
        renderer = mujoco.Renderer(m, height=height, width=width)
    except BaseException as err:  # noqa: BLE001 - report any failure to make a context
        print(json.dumps({"error": f"{type(err).__name__}: {err}"}))
        return 3
    try:
        with renderer:
            d = mujoco.MjData(m)
            cam = mujoco.MjvCamera()
            mujoco.mjv_defaultFreeCamera(m, cam)
            cam.azimuth, cam.elevation = float(frames["azimuth"]), float(frames["elevation"])
            paths = []
            for i, q in enumerate(frames["qpos"]):
                d.qpos[:] = q
                mujoco.mj_forward(m, d)
                if i == 0 and m.nbody > 1:  # aim at the robot (body 1 is its root), fixed for all frames
                    cam.lookat[:] = d.subtree_com[1]
                    reach = np.linalg.norm(d.xpos[1:] - d.subtree_com[1], axis=1).max()
                    cam.distance = float(frames["distance"]) or max(4.0 * reach, 0.5)
                    if "lookat" in frames and np.all(np.isfinite(frames["lookat"])):
                        cam.lookat[:] = frames["lookat"]  # the descriptor's mujoco.camera.lookat
                renderer.update_scene(d, camera=cam)
                path = f"{out_dir}/{frames['prefix']}{i:05d}.png"
                Image.fromarray(renderer.render()).save(path)
                paths.append(path)
    except BaseException as err:  # noqa: BLE001
        print(json.dumps({"error": f"{type(err).__name__}: {err}"}))
        return 4
    print(json.dumps({"paths": paths}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
