"""Where a cdtsqp recording keeps what: entity paths and format constants shared by writer and reader.

Analysed quantities are float64 ``Scalars`` (exact); transforms are float32 and only for viewing.
Entities are few on purpose: each per-tick entity is one chunk, and the cost of writing a file
grows with the number of chunks (about 0.3 ms each for 2000 ticks) more than with their width.

    /cdtsqp/meta              TextDocument (static): JSON of RunMeta + format, status names, ticks
    /cdtsqp/data              Scalars (1 + n + 32): t [s] | at_stop (n, 1.0 where a joint sits at a
                              mechanical stop) | x1 | x2 | x_a | x_r (8 dual-quaternion coefficients each)
    /plots/tasks              Scalars (2k): ‖e‖ of each task, then the tolerance of each task
    /plots/sigma              Scalars [σ_min, damping]
    /plots/q/<joint>          Scalars [q, q_min, q_max]  [rad]
    /plots/qdot               Scalars (n) [rad/s]
    /plots/timing             Scalars [tick µs, solve µs]
    /plots/status             Scalars [status code, fallback 0/1, χ]
    /plots/constraints        Scalars (c): each constraint's margin d − d_safe (recording/closest.py)
    /world/constraints/<name> the closest pair of a collision constraint per tick (Arrows3D)
    /log                      TextLog of the run's events (stops, fallbacks, NaN stops, contacts)
    /log/analysis             TextLog derived at writing: convergence, constraint violations,
                              anomaly flags (recording/events.py; not read back)
    /world/robot/<body>[/<geom>]  MJCF geometry (static) and body world poses (at the first and
                              last tick and wherever the joints travelled 1 mrad since the last)
    /world/hands/x1, x2       hand frames;  /world/cdts/x_a  absolute frame;
    /world/cdts/x_r           arrow from hand 2 to x2·x_r (= hand 1 when consistent)
    /world/targets/<task>     targets (absolute ones static, relative ones drawn at hand 2)
"""

from __future__ import annotations

import re

FORMAT_NAME = "cdtsqp-recording"
FORMAT_VERSION = 2  # 2: one data entity, one task entity, χ with the status
APPLICATION_ID = "cdtsqp"
TICK = "tick"  # sequence timeline
SIM_TIME = "sim_time"  # duration timeline

META = "/cdtsqp/meta"
DATA = "/cdtsqp/data"
PLOT_TASKS = "/plots/tasks"
PLOT_SIGMA = "/plots/sigma"
PLOT_QDOT = "/plots/qdot"
PLOT_TIMING = "/plots/timing"
PLOT_STATUS = "/plots/status"
LOG = "/log"
LOG_ANALYSIS = "/log/analysis"  # events derived from the log when written (recording/events.py)
WORLD = "/world"
ROBOT = "/world/robot"
HANDS = ("/world/hands/x1", "/world/hands/x2")
X_A = "/world/cdts/x_a"
PAYLOAD = "/world/payload"  # the carried box (MuJoCo's payload), when the run had one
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


_WORDS = {"shoulder": "Sh", "elbow": "El", "wrist": "Wr", "forearm": "Fa", "joint": "J"}
SHORT = 10  # [characters] a joint panel's title that fits a grid cell of 10 panels


def short_names(names: tuple[str, ...] | list[str], width: int = SHORT) -> list[str]:
    """Joint-panel titles of at most about ``width`` characters, unique, in order: the prefix all
    names share is dropped (``panda_``), then long names lose their vowels word by word, with the
    usual arm words abbreviated (LShoulderPitch → LShPitch, LElbowRoll → LElRoll); a clash falls
    back to the full name."""
    names = [str(n) for n in names]
    cut = len(_common_prefix(names)) if len(names) > 1 else 0
    cut = cut if all(len(n) > cut for n in names) else 0
    out = []
    for n in names:
        short = n[cut:].lstrip("_")
        if len(short) > width:
            words = re.findall(r"[A-Z]?[a-z]+|[A-Z]+(?![a-z])|\d+|[^A-Za-z\d]+", short)
            short = "".join(_WORDS.get(w.lower(), w) for w in words)
        if len(short) > width:
            short = re.sub(r"(?<=[A-Za-z])[aeiou]", "", short)
        out.append(short)
    return out if len(set(out)) == len(out) else names


def _common_prefix(names: list[str]) -> str:
    """The longest prefix of every name that ends at a ``_`` (a whole word)."""
    p = names[0]
    for n in names[1:]:
        while not n.startswith(p):
            p = p[:-1]
    return p[: p.rfind("_") + 1] if "_" in p else ""


def plot_q(joint_part: str) -> str:
    return f"/plots/q/{joint_part}"
