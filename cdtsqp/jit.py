"""numba's ``njit`` for cdtsqp's kernels, with an on-disk cache that sees an edit to any kernel file.

numba keys a cached kernel on its own source file only: a kernel that calls one in another file
(``strict_kernel.strict_qp`` → ``active_set.active_set_qp``) would keep running the old callee
after that file changed. Every kernel module takes ``njit`` from here, which caches its kernels
in a directory named after a digest of all of cdtsqp's kernel sources (:data:`CACHE_DIR`), so
any edit starts a fresh cache (docs/design.md §1.2). ``NUMBA_CACHE_DIR`` set by the user wins;
when the cache root cannot be written numba keeps its default (``__pycache__`` beside the sources).
"""
from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

import numba

__all__ = ["cache_dir", "njit", "source_digest"]

PACKAGE = Path(__file__).resolve().parent
MARKER = "from cdtsqp.jit import"  # how a kernel module takes njit from here


def source_digest(paths: Iterable[Path]) -> str:
    """A digest of the files' names and contents (16 hex digits), independent of their order."""
    h = hashlib.sha256()
    for p in sorted(Path(q).resolve() for q in paths):
        h.update(str(p.relative_to(PACKAGE) if p.is_relative_to(PACKAGE) else p.name).encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def kernel_sources(root: Path = PACKAGE) -> list[Path]:
    """The modules under ``root`` that compile kernels (they import njit from this module), and this module."""
    me = Path(__file__).resolve()
    return [me] + [p for p in sorted(root.rglob("*.py"))
                   if p.resolve() != me and MARKER in p.read_text(encoding="utf-8", errors="replace")]


def cache_dir() -> Path:
    """Where the kernels of this source tree are cached: ``$XDG_CACHE_HOME/cdtsqp/numba/<digest>``."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "cdtsqp" / "numba" / source_digest(kernel_sources())


def _writable_cache_dir() -> str | None:
    """The cache directory to use, or None for numba's own choice (NUMBA_CACHE_DIR set, or ours
    cannot be written)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    try:
        path = cache_dir()
        path.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError):  # (read-only or no home: numba's default beside the sources)
        return None
    return str(path) if os.access(path, os.W_OK) else None


CACHE_DIR = _writable_cache_dir()


def njit(*args, **options):
    """``numba.njit``; with ``cache=True`` the kernel is cached in :data:`CACHE_DIR`. numba fixes a
    kernel's cache path when it is decorated, so numba's setting is changed only for that moment
    (other numba users in the process keep theirs)."""
    if args and callable(args[0]):
        return njit(**options)(args[0])

    def decorate(func):
        if not (options.get("cache") and CACHE_DIR):
            return numba.njit(*args, **options)(func)
        old = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = CACHE_DIR
        try:
            return numba.njit(*args, **options)(func)
        finally:
            numba.config.CACHE_DIR = old

    return decorate
