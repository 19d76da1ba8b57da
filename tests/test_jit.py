"""cdtsqp/jit.py: kernels cached where an edit to any kernel file starts a fresh cache."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from cdtsqp import jit

ROOT = Path(__file__).resolve().parents[1]


def test_digest_follows_every_kernel_file(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    first = jit.source_digest([a, b])
    assert jit.source_digest([b, a]) == first  # (the order of discovery does not matter)
    b.write_text("y = 3\n")  # an edit to the callee's file alone
    assert jit.source_digest([a, b]) != first
    b.write_text("y = 2\n")
    assert jit.source_digest([a, b]) == first


def test_kernel_sources_are_the_modules_that_compile():
    found = {p.relative_to(ROOT / "cdtsqp").as_posix() for p in jit.kernel_sources()}
    for module in ("jit.py", "control/active_set.py", "control/strict_kernel.py", "control/jacobi.py",
                   "cdts/kernel.py", "tasks/kernel.py", "limits/distance.py"):
        assert module in found
    assert "control/qp.py" not in found and "cli/main.py" not in found
    # every module that compiles a kernel takes njit from cdtsqp.jit (else its cache would not follow)
    plain = [p for p in (ROOT / "cdtsqp").rglob("*.py") if "from numba import njit" in p.read_text()]
    assert plain == []


def test_kernels_are_cached_in_the_digest_directory_and_numba_is_left_as_it_was():
    from cdtsqp.control.active_set import active_set_qp
    from cdtsqp.control.strict_kernel import strict_qp

    if jit.CACHE_DIR is None:
        pytest.skip("NUMBA_CACHE_DIR is set, or no writable cache root: numba's own choice")
    assert Path(jit.CACHE_DIR) == jit.cache_dir()
    for kernel in (active_set_qp, strict_qp):
        assert kernel._cache._cache_path.startswith(jit.CACHE_DIR)
    assert numba.config.CACHE_DIR == os.environ.get("NUMBA_CACHE_DIR", "")


def test_numba_cache_dir_set_by_the_user_wins(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    code = ("from cdtsqp import jit; from cdtsqp.control.active_set import active_set_qp as k; "
            "print(jit.CACHE_DIR, k._cache._cache_path)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    ours, path = out.split()
    assert ours == "None" and path.startswith(str(tmp_path))
