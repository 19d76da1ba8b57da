"""The house: the public API resolves and stays light; no import circle; no import upwards."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import cdtsqp

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "cdtsqp"
# Layers from the bottom up: a module may import its own layer or lower ones, never higher.
LAYERS = [
    {"errors", "dq", "data", "version", "jit"},
    {"robot"},
    {"cdts"},
    {"tasks"},
    {"limits"},
    {"control"},
    {"sim"},
    {"scenario"},
    {"run"},
    {"recording"},
    {"analysis", "service", "sweep"},
    {"cli"},
]
RANK = {name: k for k, layer in enumerate(LAYERS) for name in layer}


def _room(module: str) -> str | None:
    """The layer name of a cdtsqp module (``cdtsqp.control.qp`` -> ``control``)."""
    parts = module.split(".")
    if parts[0] != "cdtsqp" or len(parts) < 2:
        return None
    return parts[1]


def _imports() -> dict[str, set[str]]:
    """module -> the cdtsqp modules it imports (anywhere in the file, function bodies included)."""
    out: dict[str, set[str]] = {}
    files = [(p, "cdtsqp." + ".".join(p.relative_to(PKG).with_suffix("").parts)) for p in PKG.rglob("*.py")]
    files += [(p, "cdtsqp.cli." + p.stem) for p in (ROOT / "cli").glob("*.py")]
    for path, mod in files:
        mod = mod.removesuffix(".__init__")
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                deps.add(node.module)
                deps.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        out[mod] = {d for d in deps if d.startswith("cdtsqp.")}
    return out


def test_no_import_runs_up_a_layer():
    bad = []
    for mod, deps in _imports().items():
        here = _room(mod)
        if here not in RANK:
            continue  # cdtsqp/__init__.py (the lazy public face)
        for d in deps:
            there = _room(d)
            if there in RANK and RANK[there] > RANK[here]:
                bad.append(f"{mod} -> {d}")
    assert not bad, "imports from a lower layer to a higher one:\n" + "\n".join(sorted(bad))


def test_every_package_has_a_layer():
    rooms = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    rooms |= {p.stem for p in PKG.glob("*.py") if p.stem != "__init__"}
    assert rooms - set(RANK) == set(), "place new subpackages in LAYERS"


def test_no_import_circle_between_modules():
    imports = _imports()
    graph = {m: {d for d in deps if d in imports and not d.startswith(m + ".")} for m, deps in imports.items()}
    graph.pop("cdtsqp", None)  # the lazy public face imports nothing at run time
    done: set[str] = set()
    for root in sorted(graph):  # iterative depth-first search; a grey node met again closes a circle
        if root in done:
            continue
        stack, grey = [(root, iter(sorted(graph[root])))], {root}
        while stack:
            node, it = stack[-1]
            nxt = next((d for d in it if d in graph and d not in done), None)
            if nxt is None:
                stack.pop()
                grey.discard(node)
                done.add(node)
            elif nxt in grey:
                cycle = [n for n, _ in stack][[n for n, _ in stack].index(nxt):] + [nxt]
                raise AssertionError("import circle: " + " -> ".join(cycle))
            else:
                grey.add(nxt)
                stack.append((nxt, iter(sorted(graph[nxt]))))


def test_the_tick_never_imports_the_yaml_layer_or_the_recorder():
    low = {"robot", "cdts", "tasks", "limits", "control"}
    for mod, deps in _imports().items():
        if _room(mod) in low:
            assert not {d for d in deps if _room(d) in {"scenario", "run", "recording", "analysis", "service"}}, mod


def test_the_public_api_resolves():
    # issue 11 asked for about 30 names; each capability since (moving targets, constraints, your own
    # robot, reproduction, sweeps) adds a few. The cap keeps the flat namespace a list a reader can scan.
    assert 25 <= len(cdtsqp.__all__) <= 60
    for name in cdtsqp.__all__:
        assert getattr(cdtsqp, name) is not None, name


def test_import_cdtsqp_is_light():
    code = "import sys, cdtsqp; print(sorted(m for m in ('numba', 'mujoco', 'rerun', 'pinocchio', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_version_is_the_projects():
    import tomllib

    assert cdtsqp.__version__ == tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_cdts_function_survives_its_subpackage_being_imported_first():
    # `cdtsqp.cdts` names both the public function and the subpackage; importing a submodule
    # first used to leave the name bound to the module ("'module' object is not callable").
    code = ("import numpy as np, cdtsqp; cdtsqp.ControlStep; import cdtsqp.cdts.kernel; "
            "from cdtsqp.cdts.space import cdts; r = cdtsqp.load_robot('nao_h25'); "
            "p = cdtsqp.arm_poses(r, np.full(r.n, 0.1)); "
            "print(np.array_equal(cdtsqp.cdts(p).x_r, cdts(p).x_r))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "True", out.stderr
