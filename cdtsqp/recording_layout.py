"""Where a cdtsqp recording keeps what: entity paths and format constants shared by writer and reader.

Analysed quantities are float64 ``Scalars`` (exact); transforms are float32 and only for viewing.

    /cdtsqp/meta              TextDocument (static): JSON of RunMeta + format, status names, ticks
    /cdtsqp/data/t            Scalars [s] simulated time of each tick
    /cdtsqp/data/at_stop      Scalars (n) 1.0 where a joint sits at a mechanical stop
    /cdtsqp/data/poses        Scalars (32) x1 | x2 | x_a | x_r, 8 dual-quaternion coefficients each
    /plots/tasks/<task>       Scalars [‖e‖, tol]
    /plots/sigma              Scalars [σ_min, damping]
    /plots/chi                Scalars [χ]
    /plots/q/<joint>          Scalars [q, q_min, q_max]  [rad]
    /plots/qdot               Scalars (n) [rad/s]
    /plots/timing             Scalars [tick µs, solve µs]
    /plots/status             Scalars [status code, fallback 0/1]
    /log                      TextLog of the run's events
    /world/robot/<body>[/<geom>]  MJCF geometry (static) and body world poses (per tick)
    /world/hands/x1, x2       hand frames;  /world/cdts/x_a  absolute frame;
    /world/cdts/x_r           arrow from hand 2 to x2·x_r (= hand 1 when consistent)
    /world/targets/<task>     targets (absolute ones static, relative ones drawn at hand 2)
"""

from __future__ import annotations

import re

FORMAT_NAME = "cdtsqp-recording"
FORMAT_VERSION = 1
APPLICATION_ID = "cdtsqp"
TICK = "tick"  # sequence timeline
SIM_TIME = "sim_time"  # duration timeline

META = "/cdtsqp/meta"
DATA_T = "/cdtsqp/data/t"
DATA_STOP = "/cdtsqp/data/at_stop"
DATA_POSES = "/cdtsqp/data/poses"
PLOT_SIGMA = "/plots/sigma"
PLOT_CHI = "/plots/chi"
PLOT_QDOT = "/plots/qdot"
PLOT_TIMING = "/plots/timing"
PLOT_STATUS = "/plots/status"
LOG = "/log"
WORLD = "/world"
ROBOT = "/world/robot"
HANDS = ("/world/hands/x1", "/world/hands/x2")
X_A = "/world/cdts/x_a"
X_R = "/world/cdts/x_r"
TARGETS = "/world/targets"


def part(name: str) -> str:
    """A name made safe as one entity-path part (letters, digits, ``_-.``; others become ``_``)."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name) or "_"


def parts(names: tuple[str, ...] | list[str]) -> list[str]:
    """Safe, unique path parts for a list of names (a clash gets the index appended)."""
    out: list[str] = []
    for i, n in enumerate(names):
        p = part(n)
        out.append(p if p not in out else f"{p}_{i}")
    return out


def plot_task(task_part: str) -> str:
    return f"/plots/tasks/{task_part}"


def plot_q(joint_part: str) -> str:
    return f"/plots/q/{joint_part}"
