"""Run a shipped spec under one controller, write its Rerun recording, read it back into numpy.

A recording holds everything a run logged (Θ, q̇, the task errors, σ_min, the poses, events) and
the run's metadata, so analyses need only the .rrd file.
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import cdtsqp
from cdtsqp.data import TASKS_DIR

scenario = cdtsqp.load_scenario(TASKS_DIR / "nao_tray.yaml")
result = cdtsqp.run_scenario(scenario, "qp-sri")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()) / "nao_tray-qp-sri.rrd"
cdtsqp.write_recording(result.log, out, model_path=scenario.robot.model_path)

log = cdtsqp.read_recording(out)  # a RunLog: numpy arrays, one row per tick
print(f"{out}: {log.ticks} ticks of {log.meta.spec_name} under {log.meta.controller}")
print("Θ", log.q.shape, "[rad]; q̇", log.qdot.shape, "[rad/s]; x_a", log.x_a.shape)
print("max |q̇| =", f"{np.abs(log.qdot).max():.3f} rad/s; min σ_min =", f"{log.sigma_min.min():.2e}")
for k, name in enumerate(log.meta.task_names):
    print(f"{name:12s} ‖e‖: {log.err[0, k]:.2e} -> {log.err[-1, k]:.2e} [{log.meta.task_unit(name)}]")
assert np.array_equal(log.q, result.log.q)  # what was computed is what was read back
