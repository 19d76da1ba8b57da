"""cdtsqp: two-arm control in the cooperative dual task-space (CDTS), closed-form and QP."""

__version__ = "0.1.0"
