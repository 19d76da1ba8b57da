"""make_controller: a controller config -> a ClosedFormController or a QpController."""

from __future__ import annotations

from typing import Any

from cdtsqp.control.base import Controller
from cdtsqp.control.config import ClosedFormConfig, parse_config


def make_controller(name: str, config: Any) -> Controller:
    """Build the controller a (validated or raw) config describes; ``name`` labels its outputs."""
    cfg = parse_config(config)
    if isinstance(cfg, ClosedFormConfig):
        from cdtsqp.control.closed_form import ClosedFormController

        return ClosedFormController(name, cfg)
    from cdtsqp.control.qp import QpController

    return QpController(name, cfg)
