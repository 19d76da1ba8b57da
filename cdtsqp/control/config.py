"""The controllers' config models (problem, command and protocol: control/base.py; factory: control/factory.py).

A controller maps one tick's task terms (``ė = −N q̇``, cdtsqp/tasks/terms.py) and the joint-velocity
box (cdtsqp/limits/velocity_box.py) to a joint-velocity command. Two families share this front:
``closed_form`` (the paper's laws (7)–(10), cdtsqp/control/closed_form.py) and ``qp`` (hard limits,
soft or strict priorities, cdtsqp/control/qp.py). Configs are pydantic models, a union discriminated
on ``type``, validated once when a spec is read.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, field_validator

from cdtsqp.control.inversions import Dls, Method, Pinv, Sri, Tsvd

_FIELDS = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

# Every float is strict (a number, not a bool or a string) and finite (no .nan/.inf).
# Defaults are the paper's simulation values (§IV): λ_DLS = 1e-4, λ_Max = 1e-2, μ = 1e-2, β = 1e-4.


class ClosedFormConfig(BaseModel):
    """The paper's closed-form laws; `inversion` picks N⁺ (units of σ are those of N)."""

    model_config = _FIELDS
    type: Literal["closed_form"] = "closed_form"
    inversion: Literal["pinv", "tsvd", "dls", "sri"] = "sri"
    threshold: float = Field(1e-2, gt=0, strict=True, allow_inf_nan=False, description="tsvd: σ_i < threshold are dropped [unit of N]")
    lambda_: float = Field(1e-4, gt=0, strict=True, allow_inf_nan=False, alias="lambda", description="dls: λ_DLS [unit of N]")
    lambda_max: float = Field(1e-2, gt=0, strict=True, allow_inf_nan=False, description="sri: λ_Max of eq. (11) [unit of N]")
    mu: float = Field(1e-2, gt=0, strict=True, allow_inf_nan=False, description="sri: μ, width of the singular region [unit of N]")
    beta: float = Field(1e-4, ge=0, strict=True, allow_inf_nan=False, description="sri: β, constant damping on all directions [unit of N]")
    null_space: Literal["law8", "gradient"] = Field(
        "law8", description="secondary step z: 'law8' = (N_s P)⁺ (K_s e_s − N_s N⁺ K e) (eqs. 8, 10); 'gradient' = "
        "gradient projection −K_s ∇c (Liégeois; c = |e_s| for a one-row task, ½‖e_s‖² otherwise; docs/design.md §5.2)")
    secondary_inversion: Literal["own", "dls"] = Field(
        "own", description="law8: (N_s P)⁺ by the controller's own inversion, or one fixed DLS "
        "(λ = secondary_lambda) for every controller, so only the main-task inversions differ")
    secondary_lambda: float = Field(1e-2, gt=0, strict=True, allow_inf_nan=False,
                                    description="λ of the fixed DLS (N_s P)⁺ [unit of N_s]")
    feedforward: bool = Field(True, strict=True, description="moving targets: add the feed-forward of "
                              "ḣ_des (docs/design.md §4.1); false: track like a constant target")

    def method(self) -> Method:
        """The typed inversion parameters this config selects."""
        return inversion_method(self.inversion, self)

    def secondary_method(self) -> Method:
        """The inversion of (N_s P) in law (8): the main one, or the fixed DLS."""
        return Dls(self.secondary_lambda) if self.secondary_inversion == "dls" else self.method()


class QpConfig(BaseModel):
    """The QP path: min Σ w‖N q̇ − K e‖² + q̇ᵀ D q̇ s.t. the velocity box."""

    model_config = _FIELDS
    type: Literal["qp"] = "qp"
    damping: Literal["dls", "sri", "none"] = "sri"
    lambda_: float = Field(1e-4, gt=0, strict=True, allow_inf_nan=False, alias="lambda", description="dls: D = λ²I; also the dls fallback [unit of N]")
    lambda_max: float = Field(1e-2, gt=0, strict=True, allow_inf_nan=False, description="sri: λ_Max of eq. (11) [unit of N]")
    mu: float = Field(1e-2, gt=0, strict=True, allow_inf_nan=False, description="sri: μ [unit of N]")
    beta: float = Field(1e-4, ge=0, strict=True, allow_inf_nan=False, description="sri: β [unit of N]")
    solver: str = Field("daqp", description="QP solver by name (cdtsqp.control.solvers.available_solvers())")
    priority: Literal["soft", "strict"] = "soft"
    fallback: Literal["dls", "zero"] = Field("dls", description="command used when the solver fails")
    limit_gain: float = Field(0.5, gt=0, strict=True, allow_inf_nan=False, le=1, description="γ of the position bounds in velocity_box [1]")
    tolerance: float = Field(1e-10, gt=0, strict=True, allow_inf_nan=False, le=1e-3, description="tolerance of iterative solvers (≤ 1e-9 advised) [1]")
    shortcut: bool = Field(True, description="skip the solver when the unconstrained optimum (closed form from "
                           "the level's SVD) lies inside the box: it is then the QP's solution; with daqp or "
                           "quadprog, a strict level or one soft level with a bound active is solved by the "
                           "compiled active set instead (their answer, docs/design.md §5.4); false: the solver "
                           "runs on every tick")
    feedforward: bool = Field(True, strict=True, description="moving targets: add the feed-forward of "
                              "ḣ_des (docs/design.md §4.1); false: track like a constant target")

    @field_validator("solver")
    @classmethod
    def _known_solver(cls, v: str) -> str:
        from cdtsqp.control.solvers import available_solvers

        names = available_solvers()
        if v not in names:
            raise ValueError(f"unknown QP solver {v!r}; available: {', '.join(names)}")
        return v

    def method(self) -> Method | None:
        """The inversion whose damping D mirrors (None for damping: none)."""
        return None if self.damping == "none" else inversion_method(self.damping, self)


ControllerConfig = Annotated[Union[ClosedFormConfig, QpConfig], Field(discriminator="type")]
_ADAPTER: TypeAdapter = TypeAdapter(ControllerConfig)


def parse_config(data: Any) -> ClosedFormConfig | QpConfig:
    """Validate a mapping (from YAML) into a config model; raises pydantic.ValidationError."""
    if isinstance(data, (ClosedFormConfig, QpConfig)):
        return data
    return _ADAPTER.validate_python(data)


def inversion_method(kind: str, cfg: ClosedFormConfig | QpConfig) -> Method:
    """Typed inversion parameters for ``kind`` ∈ {pinv, tsvd, dls, sri} from a config."""
    if kind == "pinv":
        return Pinv()
    if kind == "tsvd":
        return Tsvd(cfg.threshold)  # type: ignore[union-attr]
    if kind == "dls":
        return Dls(cfg.lambda_)
    if kind == "sri":
        return Sri(cfg.lambda_max, cfg.mu, cfg.beta)
    raise ValueError(f"unknown inversion {kind!r}")


