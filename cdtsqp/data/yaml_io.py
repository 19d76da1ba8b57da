"""Reading user files (task specs, robot descriptors, ``--q-file``) with stated limits.

Every YAML file a user hands to cdtsqp goes through :func:`load_yaml`, so one place decides what is
accepted (docs/design.md §1.1: a spec is parsed and validated once, before anything runs):

- at most :data:`MAX_BYTES` (1 MiB) per file, checked before the file is read in full;
- UTF-8 text (a UTF-8 byte-order mark is allowed); a binary file (a NUL byte) or another encoding
  (Latin-1, UTF-16) is refused, naming the file and the line of the first bad byte;
- at most :data:`MAX_ALIASES` aliases (``*a``), none recursive, and at most :data:`MAX_NODES` nodes
  counted with every alias expanded: aliases are how a "billion laughs" file of a few hundred bytes
  expands to gigabytes (``yaml.safe_dump`` writes them for shared objects, so they are not refused);
- nesting at most :data:`MAX_DEPTH` mappings/sequences deep (aliases expanded);
- duplicate keys in one mapping are refused, naming the key and both lines (YAML says keys are
  unique; PyYAML would silently keep the last).

Problems are raised as the caller's :class:`~cdtsqp.errors.InputError` subclass (SpecError,
RobotError) with the file and, where known, the line: the CLI turns them into exit code 2 and one
paragraph. The result keeps the line of every mapping key and sequence item, for error messages
that point at a field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cdtsqp.errors import InputError

MAX_BYTES = 1 << 20  # [bytes] 1 MiB: the largest shipped spec is ~3 kB
MAX_DEPTH = 64  # nested mappings/sequences
MAX_NODES = 100_000  # scalars, mappings and sequences in one document, aliases expanded
MAX_ALIASES = 100  # *name references in one document


@dataclass
class YamlDoc:
    """A parsed YAML document and the line (1-based) of each mapping key / sequence item."""

    data: Any
    lines: dict[tuple, int] = field(default_factory=dict)


class _Refused(Exception):
    def __init__(self, line: int | None, expected: str, got: str | None = None, field: str = ""):
        self.line, self.expected, self.got, self.field = line, expected, got, field


class _LimitedLoader(yaml.SafeLoader):
    """SafeLoader that bounds aliases, depth and node count (aliases expanded) while composing."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0
        self._aliases = 0
        self._open: set[str] = set()  # anchors whose node is still being composed
        self._size: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded nodes, depth)

    def _measure(self, node: yaml.Node) -> tuple[int, int]:
        got = self._size.get(id(node))
        if got is None:
            if isinstance(node, yaml.MappingNode):
                parts = [self._measure(x) for kv in node.value for x in kv]
            elif isinstance(node, yaml.SequenceNode):
                parts = [self._measure(x) for x in node.value]
            else:
                parts = None
            got = (1, 0) if parts is None else (1 + sum(n for n, _ in parts), 1 + max((d for _, d in parts), default=0))
            self._size[id(node)] = got
        return got

    def _count(self, line: int, nodes: int, depth: int) -> None:
        self._nodes += nodes
        if self._nodes > MAX_NODES:
            raise _Refused(line, f"at most {MAX_NODES} YAML nodes in one file (aliases expanded)")
        if self._depth + depth > MAX_DEPTH:
            raise _Refused(line, f"at most {MAX_DEPTH} levels of nesting")

    def compose_node(self, parent, index):  # type: ignore[override]
        event = self.peek_event()
        line = event.start_mark.line + 1
        if isinstance(event, yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _Refused(line, f"at most {MAX_ALIASES} YAML aliases (*name) in one file")
            if event.anchor in self._open:
                raise _Refused(line, "no recursive YAML alias", f"*{event.anchor} inside &{event.anchor}")
            if event.anchor in self.anchors:
                self._count(line, *self._measure(self.anchors[event.anchor]))
            return super().compose_node(parent, index)  # (an unknown alias: PyYAML's error)
        nested = isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent))
        self._count(line, 1, 1 if nested else 0)
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            self._open.add(anchor)
        self._depth += nested
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= nested
            self._open.discard(anchor)


def read_text(path: Path, source_error: type[InputError] = InputError, what: str = "text file") -> str:
    """The UTF-8 text of a user file of at most MAX_BYTES; anything else is ``source_error``."""
    path = Path(path)
    if not path.is_file():
        raise source_error(str(path), "", f"an existing {what}")
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise source_error(str(path), "", f"a {what} of at most {MAX_BYTES} bytes (1 MiB)", f"{size} bytes")
        with path.open("rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise source_error(str(path), "", f"a readable {what}", exc.strerror or type(exc).__name__) from None
    if len(raw) > MAX_BYTES:  # grew, or a special file that stat does not size
        raise source_error(str(path), "", f"a {what} of at most {MAX_BYTES} bytes (1 MiB)", "more")
    nul = raw.find(b"\0")
    if nul >= 0:
        line = raw.count(b"\n", 0, nul) + 1
        raise source_error(f"{path} (line {line})", "", f"a {what} in UTF-8, not a binary file", "a NUL byte")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        bad = raw[exc.start:exc.start + 1]
        raise source_error(f"{path} (line {line})", "", f"a {what} in UTF-8 (save it as UTF-8)",
                           f"byte 0x{bad.hex()} at offset {exc.start}, not UTF-8 (Latin-1? binary?)") from None
    return text


def load_yaml(path: Path, source_error: type[InputError] = InputError, what: str = "YAML file") -> YamlDoc:
    """Parse a user YAML file within the limits above; problems are ``source_error`` naming the file."""
    path = Path(path)
    text = read_text(path, source_error, what)
    loader = _LimitedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return YamlDoc(None, {})
        lines: dict[tuple, int] = {}
        _walk(node, (), lines)
        data = loader.construct_document(node)
    except _Refused as exc:
        where = f"{path} (line {exc.line})" if exc.line else str(path)
        raise source_error(where, exc.field, exc.expected, exc.got) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"{path} (line {mark.line + 1})" if mark else str(path)
        raise source_error(where, "", "valid YAML", str(getattr(exc, "problem", None) or exc)) from None
    except (ValueError, TypeError, OverflowError, RecursionError) as exc:  # e.g. an int of 10⁵ digits
        raise source_error(str(path), "", "valid YAML values", f"{type(exc).__name__}: {str(exc)[:120]}") from None
    finally:
        loader.dispose()
    return YamlDoc(data, lines)


def _walk(node: yaml.Node, path: tuple, lines: dict[tuple, int]) -> None:
    """Record lines; refuse duplicate keys (depth is bounded by the loader, so recursion is safe)."""
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        seen: dict[Any, int] = {}
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else None
            line = k.start_mark.line + 1
            if key is not None and key != "<<":
                if key in seen:
                    raise _Refused(line, f"each key once in a mapping (first '{key}' on line {seen[key]})",
                                   f"duplicate key '{key}'", _dotted(path + (key,)))
                seen[key] = line
            _walk(v, path + (key,), lines)
            lines[path + (key,)] = line
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            _walk(v, path + (i,), lines)


def _dotted(path: tuple) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out
