"""Every path a command writes, checked before any work, and files that appear atomically.

docs/design.md §7 (outputs): a command resolves and tests each output path *first* — before a
run is computed — so a bad path costs nothing: an existing file is refused unless ``force``, a
file where a folder is needed (or the reverse) and a folder that cannot be written are refused,
each as an :class:`~cdtsqp.errors.InputError` naming the option (the CLI: exit 2). Names that
become parts of file names (a spec's ``name``, controller names) must be *safe names*, so a
recording can never land outside its folder. :func:`atomic_path` writes aside and renames, so a
reader (or a crash) never sees a half-written file under the final name.
"""

from __future__ import annotations

import os
import re
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from cdtsqp.errors import InputError

#: What a name used inside a file name may hold: letters, digits, '.', '_', '-'; no leading dot.
SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,127}")
SAFE_NAME_TEXT = "a name of letters, digits, '.', '_' and '-' (at most 128, not starting with '.')"


def safe_name(value: object, source: str, field: str) -> str:
    """``value`` if it is a safe name for a file name, else InputError naming ``source`` and ``field``."""
    text = str(value)
    if not isinstance(value, str) or not SAFE_NAME.fullmatch(text):
        raise InputError(source, field, SAFE_NAME_TEXT, repr(text))
    return text


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe(folder: Path, option: str, field: str, shown: Path) -> None:
    """Create and remove a temp file in ``folder`` (permission bits say little when run as root)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".cdtsqp-probe-", dir=folder)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise InputError(option, field, "a writable folder", f"{shown} ({exc.strerror or exc})") from None


def check_folder(path: Path, option: str, field: str = "") -> Path:
    """A folder to write into (it may not exist yet): resolved; InputError if it, or the nearest
    existing folder above it, is a file or cannot be written. Creates nothing."""
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise InputError(option, field, "a folder", f"{path}, which is a file")
    base = _existing_ancestor(path.resolve())
    if not base.is_dir():
        raise InputError(option, field, "a folder", f"{path}: {base} is a file")
    _probe(base, option, field, path)
    return path


def check_file(path: Path, option: str, force: bool = False) -> Path:
    """A file to write: InputError if it is a folder, exists (unless ``force``), or its folder
    is a file or cannot be written. Creates nothing."""
    path = Path(path).expanduser()
    if path.is_dir():
        raise InputError(option, "", "a file path", f"{path}, which is a folder")
    if path.exists() and not force:
        raise InputError(option, "", "a path that does not exist yet (or --force to replace it)",
                         f"{path}, which exists")
    check_folder(path.parent, option)
    return path


def check_files(paths: list[Path], option: str, force: bool = False) -> list[Path]:
    """:func:`check_file` on each; two outputs with the same path are refused too."""
    seen: set[Path] = set()
    for p in paths:
        check_file(p, option, force)
        key = Path(os.path.abspath(p))
        if key in seen:
            raise InputError(option, "", "one file per output", f"{p} twice")
        seen.add(key)
    return paths


def inside(path: Path, folder: Path, option: str) -> Path:
    """``path`` if it resolves inside ``folder`` (a second line behind :func:`safe_name`)."""
    p, f = Path(os.path.abspath(path)), Path(os.path.abspath(folder))
    if f != p and f not in p.parents:
        raise InputError(option, "", f"a path inside {folder}", str(path))
    return path


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temp path in ``path``'s folder to write; renamed onto ``path`` on success, removed on
    any failure or interrupt (no ``.part`` file is left behind)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # a fresh name, not a mkstemp file: the writer creates it with the usual permissions (umask)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.part")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
