"""The cooperative dual task-space (paper §II): x_r, x_a, their Jacobians, the primitives.

``cdtsqp.cdts`` is both this subpackage and the public function :func:`cdtsqp.cdts.space.cdts`.
Importing any ``cdtsqp.cdts.*`` module binds the name ``cdts`` on the ``cdtsqp`` package to
this subpackage, which would hide the function; so the subpackage is callable and forwards to
it: ``cdtsqp.cdts(arm_poses)`` works whatever was imported first.
"""

from __future__ import annotations

import sys
import types


class _CallablePackage(types.ModuleType):
    def __call__(self, *args, **kwargs):
        from cdtsqp.cdts.space import cdts

        return cdts(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
