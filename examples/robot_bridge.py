"""A robot's end of `cdtsqp serve`: the NAO tray controller as a service, a bridge that sends Θ and
gets q̇ back over UDP on loopback, and a tray target streamed with every tick.

The service runs in a thread of this process so the example is self-contained; a real robot runs
`cdtsqp serve tasks/nao_tray.yaml --bind udp://127.0.0.1:5555` and only the client part below
(docs/protocol.md). The bridge plays the robot with a kinematic integration. Service and bridge
share this process's interpreter here, so the round trip printed is slower than across two
processes (`python benchmarks/bench_service.py` measures that).
"""

import threading
import time

import numpy as np

import cdtsqp
from cdtsqp.data import TASKS_DIR

scenario = cdtsqp.load_scenario(TASKS_DIR / "nao_tray.yaml")
service = cdtsqp.Service(scenario, cdtsqp.ServiceConfig(bind="udp://127.0.0.1:*", record=False))
threading.Thread(target=service.serve, kwargs={"handle_signals": False}, daemon=True).start()

robot, dt = scenario.robot, scenario.dt  # dt [s]: the period the controller assumes
theta = scenario.theta0.copy()  # Θ [rad], as the robot would measure it
tray = next(t.target for t in scenario.spec.tasks if t.name == "tray_pose")  # the spec's tray target
round_trips = []  # [µs]
with cdtsqp.Client(service.endpoint, timeout=2.0) as client:
    client.hello(robot.name, robot.joint_names, controller="qp-sri")
    for k in range(2400):  # 12 s of robot time, sent as fast as the service answers
        t = k * dt
        lift = 0.02 * min(t / 2.0, 1.0)  # [m]: the tray rises 2 cm over the first 2 s, then holds
        target = {"tray_pose": {"position": [tray.position[0], tray.position[1], tray.position[2] + lift],
                                "rpy": list(tray.rpy)}}
        t0 = time.perf_counter()
        cmd = client.tick(theta, t, targets=target)
        round_trips.append((time.perf_counter() - t0) * 1e6)
        if cmd.fallback:
            print(f"tick {k}: {cmd.solver_status}")
        theta = theta + dt * cmd.qdot  # the robot moves (explicit Euler)
    bye = client.bye()
service.stop()

print(f"{bye.ticks} ticks; round trip median {np.median(round_trips):.0f} µs, "
      f"p99 {np.percentile(round_trips, 99):.0f} µs")
for name, err in cmd.task_errors.items():
    print(f"{name:12s} final ‖e‖ = {err:.2e}")
print(f"tray height {cdtsqp.dq.translation(cmd.x_a)[2]:.4f} m (target {tray.position[2] + 0.02:.4f} m)")
