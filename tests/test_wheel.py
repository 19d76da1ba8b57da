"""The package as a wheel: what it ships, and that the CLI works installed, away from the checkout.

Builds the wheel from a copy of the checkout (no build isolation: nothing is downloaded; the
``test`` extra brings a setuptools new enough), installs it with ``--no-deps`` into a folder and
runs the CLI from a working directory outside the checkout with only that folder on PYTHONPATH
(the test environment provides the dependencies).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP_COPY = shutil.ignore_patterns(".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__",
                                   ".pytest_cache", ".hypothesis", "logs", "tests", "*.rrd")


def _setuptools_ok() -> bool:
    try:
        import setuptools
    except ImportError:
        return False
    return int(setuptools.__version__.split(".")[0]) >= 77


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    if not _setuptools_ok():
        pytest.skip("needs setuptools>=77 in the test environment (pip install -e '.[test]')")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=SKIP_COPY)  # a clean tree: no stale build/ in the wheel
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(tmp / "dist"), str(src)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    (whl,) = (tmp / "dist").glob("cdtsqp-*.whl")
    return whl


def test_wheel_ships_the_cli_robots_and_tasks_inside_the_package(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "cdtsqp/cli/main.py" in names and "cdtsqp/data/__init__.py" in names
    for pattern in ("cdtsqp/data/robots/{}.yaml", "cdtsqp/data/robots/{}.xml"):
        for robot in ("nao_h25", "panda_dual"):
            assert pattern.format(robot) in names
    assert {"cdtsqp/data/tasks/nao_tray.yaml", "cdtsqp/data/tasks/panda_box.yaml"} <= set(names)
    shipped = {p.relative_to(ROOT / "tasks").as_posix() for p in (ROOT / "tasks").rglob("*.yaml")}
    assert {f"cdtsqp/data/tasks/{s}" for s in shipped} <= set(names)
    assert any(n.startswith("cdtsqp/data/tasks/paper/") and n.endswith(".yaml") for n in names)
    assert not [n for n in names if n.split("/")[0] in ("cli", "robots", "tasks")]  # no top-level cli/
    top = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("top_level.txt"))).decode().split()
    assert top == ["cdtsqp"]


def _reuse_numba_cache(site: Path) -> list[Path]:
    """Copy the checkout's numba caches to where the installed modules whose source is identical
    will look for them; returns the cache folders made (for the caller to remove).

    cdtsqp/jit.py caches every kernel under one folder (``cache_dir()``: the same for both copies,
    it is a digest of the kernel sources) in a subfolder per source folder, named after its
    absolute path (numba's ``UserProvidedCacheLocator``); numba also keys a cache on the source
    file's mtime and size, so each copy gets its source's mtime. A module that differs compiles
    afresh. Only saves time: a fresh install compiles every kernel (over a minute here)."""
    from numba.core.caching import UserProvidedCacheLocator

    from cdtsqp.jit import CACHE_DIR

    if not CACHE_DIR:  # (NUMBA_CACHE_DIR set, or no writable cache: nothing to reuse)
        return []
    made: set[Path] = set()
    for installed in (site / "cdtsqp").rglob("*.py"):
        rel = installed.relative_to(site / "cdtsqp")
        source = ROOT / ("cli" / rel.relative_to("cli") if rel.parts[0] == "cli" else "cdtsqp" / rel)
        if not source.is_file() or source.read_bytes() != installed.read_bytes():
            continue
        src_dir = Path(CACHE_DIR, UserProvidedCacheLocator.get_suitable_cache_subpath(str(source)))
        caches = sorted(src_dir.glob(f"{source.stem}.*.nb[ic]"))
        if not caches:
            continue
        st = source.stat()
        os.utime(installed, ns=(st.st_atime_ns, st.st_mtime_ns))
        dest = Path(CACHE_DIR, UserProvidedCacheLocator.get_suitable_cache_subpath(str(installed)))
        dest.mkdir(parents=True, exist_ok=True)
        made.add(dest)
        for c in caches:
            shutil.copy2(c, dest / c.name)
    return sorted(made)


def test_installed_wheel_runs_the_cli_by_spec_name_outside_the_checkout(wheel, tmp_path):
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--target",
                        str(site), str(wheel)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    made = _reuse_numba_cache(site)
    try:
        _run_installed(site, tmp_path)
    finally:
        for d in made:  # (the copies would stay in the user's cache, under a temporary path's name)
            shutil.rmtree(d, ignore_errors=True)


def _run_installed(site: Path, tmp_path: Path) -> None:
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(site)}
    code = "import cdtsqp; print('cdtsqp from', cdtsqp.__file__); from cdtsqp.cli.main import app; app()"

    def cli(*args: str) -> str:
        r = subprocess.run([sys.executable, "-c", code, *args], cwd=work, env=env, capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        where = Path(r.stdout.splitlines()[0].removeprefix("cdtsqp from "))
        assert where.is_relative_to(site), where  # the wheel's copy, not the checkout's
        return r.stdout

    out = cli("robots", "--json")
    assert '"nao_h25"' in out and '"panda_dual"' in out and str(site) in out  # descriptors from the wheel
    out = cli("run", "nao_tray", "-c", "cf-sri", "--no-log")
    assert "run summary" in out and "cf-sri" in out
    assert not (work / "logs").exists()
