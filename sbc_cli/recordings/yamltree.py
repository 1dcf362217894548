"""YAML read with bounds: a tree of dicts, lists and text, aliases and nesting capped.

A rosbag2 `metadata.yaml` is YAML, and YAML can expand: nine aliases of
nine aliases make a billion nodes out of a few hundred bytes, and a
nesting of a hundred thousand levels overflows a recursive constructor.
`yaml_tree(text, max_aliases, max_depth)` builds the document from libyaml's
event stream itself (PyYAML's C parser, the pure-Python one where libyaml is
missing), one pass and no recursion: it counts aliases and depth as it goes
and stops at the first past its bound; an alias refers to the node it names
(shared, never copied), and an alias to a node that contains it is refused
as a loop. Every scalar is a `Scalar` (a `str` that remembers whether it
was plain, i.e. unquoted), so the reader decides what it expects: `as_int`
reads a plain integer, `as_text` any scalar. This module knows nothing of
bags.
"""

from __future__ import annotations

import gc
import re
from typing import Any

__all__ = ["Scalar", "YamlError", "as_int", "as_text", "yaml_tree"]

_INT = re.compile(r"[-+]?[0-9]+")
_NULL = frozenset({"", "~", "null", "Null", "NULL"})


class YamlError(ValueError):
    """Not YAML, or past a bound; the message is the problem."""


class Scalar(str):
    """A YAML scalar's text; `plain` is True when it was written without quotes."""

    plain: bool = False


def as_int(value: Any) -> int | None:
    """A plain YAML integer as an int; None for anything else."""
    if isinstance(value, Scalar) and value.plain and _INT.fullmatch(value):
        return int(value)
    return None


def as_text(value: Any) -> str | None:
    """Any scalar's text ('' for a plain null); None for a list or mapping."""
    if isinstance(value, Scalar):
        return "" if value.plain and value in _NULL else str(value)
    return None


class _Builder:
    """The document under construction: open containers and anchors."""

    def __init__(self, max_aliases: int, max_depth: int):
        self.max_aliases, self.max_depth = max_aliases, max_depth
        self.stack: list[list[Any]] = []  # [container, pending mapping key or _NO_KEY]
        self.anchors: dict[str, Any] = {}
        self.open: set[int] = set()
        self.aliases = 0
        self.root: Any = None
        self.documents = 0

    def add(self, node: Any) -> None:
        if not self.stack:
            self.root = node
            return
        top = self.stack[-1]
        if isinstance(top[0], list):
            top[0].append(node)
        elif top[1] is _NO_KEY:
            if not isinstance(node, Scalar):
                raise YamlError("a mapping key that is a list or mapping (not a name)")
            top[1] = node
        else:
            top[0][top[1]] = node
            top[1] = _NO_KEY

    def start(self, node: Any, anchor: str | None) -> None:
        if len(self.stack) >= self.max_depth:
            raise YamlError(f"nested more than {self.max_depth} levels deep "
                            "(inputs.max_yaml_depth)")
        self.add(node)
        if anchor is not None:
            self.anchors[anchor] = node
        self.open.add(id(node))
        self.stack.append([node, _NO_KEY])

    def end(self) -> None:
        node, key = self.stack.pop()
        if key is not _NO_KEY:
            raise YamlError("a mapping key without a value")
        self.open.discard(id(node))

    def alias(self, anchor: str) -> None:
        self.aliases += 1
        if self.aliases > self.max_aliases:
            raise YamlError(f"more than {self.max_aliases} YAML aliases (inputs.max_yaml_aliases;"
                            " rosbag2 writes none): an alias bomb?")
        if anchor not in self.anchors:
            raise YamlError(f"the alias *{anchor[:40]} names no anchor before it")
        node = self.anchors[anchor]
        if id(node) in self.open:
            raise YamlError(f"the alias *{anchor[:40]} lies inside the node it names (a loop)")
        self.add(node)

    def scalar(self, value: str, plain: bool, anchor: str | None) -> None:
        node = Scalar(value)
        node.plain = plain
        if anchor is not None:
            self.anchors[anchor] = node
        self.add(node)


_NO_KEY: Any = object()


def yaml_tree(text: str, max_aliases: int, max_depth: int) -> Any:
    """The one document of `text` as dicts, lists and `Scalar`s (module docstring)."""
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    b = _Builder(max_aliases, max_depth)
    collecting = gc.isenabled()
    gc.disable()  # the tree holds no cycle (loops are refused); collecting costs a third
    try:
        for ev in yaml.parse(text, Loader=loader):
            if isinstance(ev, yaml.ScalarEvent):
                b.scalar(ev.value, bool(ev.implicit and ev.implicit[0]) and not ev.style,
                         ev.anchor)
            elif isinstance(ev, yaml.MappingStartEvent):
                b.start({}, ev.anchor)
            elif isinstance(ev, yaml.SequenceStartEvent):
                b.start([], ev.anchor)
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                b.end()
            elif isinstance(ev, yaml.AliasEvent):
                b.alias(ev.anchor)
            elif isinstance(ev, yaml.DocumentStartEvent):
                b.documents += 1
                if b.documents > 1:
                    raise YamlError("more than one YAML document")
    except yaml.YAMLError as e:
        first = str(e).strip().splitlines()
        raise YamlError(f"not valid YAML ({' '.join(first[:1]) or type(e).__name__})") from None
    finally:
        if collecting:
            gc.enable()
    return b.root
