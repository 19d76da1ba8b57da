"""Where a model file and its meshes are: ``PACKAGE:ROBOT`` names and ``package://`` URIs.

A descriptor's ``model`` is a path relative to the descriptor, or ``PACKAGE:ROBOT`` naming a robot
of an installed description package (``example-robot-data:baxter``, the optional ``robots`` extra;
docs/design.md §8). A URDF's ``package://PKG/rest`` mesh URI resolves against, in this order: the
model file's own tree (an ancestor folder named ``PKG``), then the installed description packages'
``share`` folders, then ``ROS_PACKAGE_PATH`` / ``AMENT_PREFIX_PATH``. Nothing is downloaded.
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from cdtsqp.errors import RobotError

# Installed description packages: PyPI distribution -> folder (inside it) holding the robots.
DESCRIPTION_PACKAGES = {"example-robot-data": "cmeel.prefix/share/example-robot-data/robots"}
_REF = re.compile(r"^(?P<pkg>[A-Za-z][\w.-]*):(?P<robot>[A-Za-z][\w.-]*)$")
_URI = re.compile(r"""filename\s*=\s*["']package://([^/"']+)/([^"']*)["']""")
MODEL_SUFFIXES = (".urdf", ".xml")


def is_package_ref(model: str) -> bool:
    """True for a ``PACKAGE:ROBOT`` name (``example-robot-data:baxter``)."""
    return _REF.match(model) is not None


@lru_cache(maxsize=None)
def _robots_dir(pkg: str) -> Path | None:
    """The robots folder of an installed description package, or None if it is not installed."""
    try:
        dist = metadata.distribution(pkg)
    except metadata.PackageNotFoundError:
        return None
    d = Path(dist.locate_file(DESCRIPTION_PACKAGES[pkg]))
    return d if d.is_dir() else None


def package_robots(pkg: str) -> dict[str, Path]:
    """Robot name (model file stem) -> model file, for an installed description package."""
    d = _robots_dir(pkg)
    if d is None:
        return {}
    out: dict[str, Path] = {}
    for f in sorted(d.glob("*/*/*")):  # <robot>_description/{urdf,robots,mjcf}/<name>.urdf
        if f.suffix in MODEL_SUFFIXES and f.stem not in out:
            out[f.stem] = f
    return out


def resolve_model(model: str, descriptor_dir: Path, src: str, fld: str = "model") -> Path:
    """The model file named by a descriptor's ``model`` (or ``--model``); RobotError(src, fld) if none."""
    m = _REF.match(model)
    if m and not (descriptor_dir / model).exists():
        pkg, robot = m["pkg"], m["robot"]
        if pkg not in DESCRIPTION_PACKAGES:
            raise RobotError(src, fld, f"a model path, or PACKAGE:ROBOT with PACKAGE one of "
                             f"{', '.join(DESCRIPTION_PACKAGES)}", got=repr(model))
        robots = package_robots(pkg)
        if not robots:
            raise RobotError(src, fld, f"the description package {pkg!r} installed "
                             f"(pip install 'cdtsqp[robots]')", got=repr(model))
        if robot not in robots:
            raise RobotError(src, fld, f"a robot of {pkg} ({', '.join(robots)})", got=repr(robot))
        return robots[robot].resolve()
    return (descriptor_dir / model).resolve()


def package_uris(model_path: Path) -> list[tuple[str, str]]:
    """Every ``package://PKG/rest`` in a URDF as (PKG, rest), in file order, without repeats."""
    text = Path(model_path).read_text(encoding="utf-8", errors="replace")
    return list(dict.fromkeys(_URI.findall(text)))


def _search_roots(model_path: Path) -> list[Path]:
    roots = [p for p in Path(model_path).resolve().parents]
    for pkg in DESCRIPTION_PACKAGES:
        d = _robots_dir(pkg)
        if d is not None:
            roots.append(d.parent.parent)  # .../share: package://example-robot-data/robots/...
    for var in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
        for p in os.environ.get(var, "").split(os.pathsep):
            if p:
                roots += [Path(p), Path(p) / "share"]
    return roots


def package_dirs(model_path: Path) -> list[str]:
    """Folders ``D`` with ``D/PKG`` existing for the packages a URDF names (Pinocchio's ``package_dirs``)."""
    out: list[str] = []
    for pkg in dict.fromkeys(p for p, _ in package_uris(model_path)):
        for root in _search_roots(model_path):
            if root.name == pkg:
                d = root.parent
            elif (root / pkg).is_dir():
                d = root
            else:
                continue
            if str(d) not in out:
                out.append(str(d))
            break
    return out


def resolve_uri(uri: str, model_path: Path) -> Path | None:
    """A mesh ``filename`` of a URDF as a file: ``package://`` as above, else relative to the model
    file (``file://`` stripped). None if no such file exists."""
    model_path = Path(model_path).resolve()
    if uri.startswith("package://"):
        pkg, _, rest = uri[len("package://"):].partition("/")
        for root in _search_roots(model_path):
            base = root if root.name == pkg else root / pkg
            f = base / rest
            if f.is_file():
                return f
        return None
    f = Path(uri.removeprefix("file://"))
    f = f if f.is_absolute() else model_path.parent / f
    return f.resolve() if f.is_file() else None
