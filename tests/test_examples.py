"""The README's Python example and every script in examples/ run as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def _run(path: Path, *args: str, cwd: Path) -> str:
    out = subprocess.run([sys.executable, str(path), *args], capture_output=True, text=True, cwd=cwd, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_readme_example_is_the_example_file_and_runs(tmp_path):
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"## Using it from Python.*?```python\n(.*?)```", readme, re.S).group(1)
    assert block == (ROOT / "examples" / "nao_tray.py").read_text()
    script = tmp_path / "readme_example.py"
    script.write_text(block)
    out = _run(script, cwd=tmp_path)
    errors = {m[0]: float(m[1]) for m in re.findall(r"^(\w+)\s+final ‖e‖ = (\S+)", out, re.M)}
    assert set(errors) == {"tray", "hands_apart"}
    assert errors["tray"] < 1e-4 and errors["hands_apart"] < 1e-6  # converged from 3 cm / 0.1 rad away


@pytest.mark.parametrize("path", [p for p in EXAMPLES if p.name != "nao_tray.py"], ids=lambda p: p.stem)
def test_example_runs(path, tmp_path):
    out = _run(path, *([str(tmp_path / "run.rrd")] if path.stem == "read_recording" else []), cwd=tmp_path)
    if path.stem == "panda_box_priority":
        errs = [float(v) for v in re.findall(r"priority 1  final ‖e‖ = (\S+)", out)]
        assert len(errs) == 2 and max(errs) < 1e-3
        assert "joints at their limits: 0" in out
    elif path.stem == "read_recording":
        assert "2000 ticks of nao_tray under qp-sri" in out and (tmp_path / "run.rrd").is_file()
    elif path.stem == "compare_controllers":
        assert "cf-dls" in out and "qp-sri" in out and "converged" in out
        assert max(len(line) for line in out.splitlines()) <= 80
    elif path.stem == "robot_bridge":  # every tick answered, none a fallback, the streamed target reached
        assert out.startswith("2400 ticks;") and "tick " not in out
        errs = {m[0]: float(m[1]) for m in re.findall(r"^(\w+)\s+final ‖e‖ = (\S+)", out, re.M)}
        assert set(errs) == {"tray_pose", "hands_apart", "mirrored"}
        assert errs["tray_pose"] < 1e-2 and errs["hands_apart"] < 1e-3 and errs["mirrored"] < 1e-2
        height, target = map(float, re.search(r"tray height (\S+) m \(target (\S+) m\)", out).groups())
        assert abs(height - target) < 0.006  # [m]: 2 cm up, followed to within a few mm (K = 0.4 1/s)
    else:
        raise AssertionError(f"add a check for {path.name}")
