"""What ``cdtsqp validate`` checks beyond the spec: the simulator ``run`` will build (docs/design.md §7).

:func:`preflight` builds the chosen simulator exactly as ``run``
does (``make_simulator``, in :func:`cdtsqp.run.runner.run`: for MuJoCo the model compiled with its actuators, gains, contact
exclusions, payload and push body) and resets it at the start pose, so a problem ``run`` would
meet is the same error, and a warning it would log (bodies in contact at the initial pose) is
returned here.
"""

from __future__ import annotations

from cdtsqp.scenario.scenario import Scenario
from cdtsqp.sim import make_simulator


def preflight(scenario: Scenario) -> list[str]:
    """Build and reset the scenario's simulator; return its start-up warnings (errors raise)."""
    sim = make_simulator(scenario.robot, scenario.spec.simulator, str(scenario.path))
    sim.reset(scenario.theta0)
    return list(getattr(sim, "reset_warnings", ()))
