"""Reading a YAML file (scenario or map) safely and within the input limits.

`yaml.safe_load` refuses arbitrary objects but not arbitrary work: nine lines of
anchors and aliases expand to a billion nodes (the alias bomb), and a few thousand
`[` exhaust Python's recursion. This loader counts while it composes, before any
Python object is built: nesting depth, aliases, and the node count with every alias
expanded; past a limit it stops with a message that names the limit. It also refuses
a key given twice in one mapping and accepts merge keys (`<<: *defaults`).
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Hashable
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.events import AliasEvent

from tamodel.errors import InputError, quote
from tamodel.limits import MAX_NESTING, MAX_YAML_ALIASES, MAX_YAML_NODES

MERGE_TAG = "tag:yaml.org,2002:merge"


class _LimitError(yaml.YAMLError):
    """A YAML document over one of the limits (reported like a syntax error)."""


class LimitedLoader(yaml.SafeLoader):
    """SafeLoader with nesting, alias and expanded-size limits and no duplicate keys."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent: yaml.Node | None, index: int) -> yaml.Node | None:
        if self.check_event(AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise _LimitError(f"more than {MAX_YAML_ALIASES} aliases")
        self._depth += 1
        if self._depth > MAX_NESTING:
            mark = self.peek_event().start_mark  # type: ignore[no-untyped-call]
            raise _LimitError(f"nested more than {MAX_NESTING} levels deep "
                              f"(line {mark.line + 1})")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def get_single_node(self) -> yaml.Node | None:
        node = super().get_single_node()
        if node is not None:
            _expanded_size(node)
        return node

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Hashable, Any]:
        """Refuse a key given twice; a key that a merge brings in may be overridden."""
        seen: set[object] = set()
        for key_node, _ in node.value:
            if key_node.tag == MERGE_TAG:
                continue
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, Hashable) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {quote(key)}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _expanded_size(root: yaml.Node) -> int:
    """Node count with aliases expanded, memoized per node; refuses cycles and bombs."""
    size: dict[int, int] = {}
    open_nodes: set[int] = set()

    def visit(node: yaml.Node, depth: int) -> int:
        key = id(node)
        if key in size:
            return size[key]
        if key in open_nodes or depth > MAX_NESTING + 1:
            raise _LimitError("a recursive alias (a node that contains itself)")
        open_nodes.add(key)
        total = 1
        if isinstance(node, yaml.SequenceNode):
            total += sum(visit(child, depth + 1) for child in node.value)
        elif isinstance(node, yaml.MappingNode):
            total += sum(visit(k, depth + 1) + visit(v, depth + 1) for k, v in node.value)
        open_nodes.discard(key)
        if total > MAX_YAML_NODES:
            raise _LimitError(f"more than {MAX_YAML_NODES} nodes once aliases are expanded "
                              "(an alias bomb?)")
        size[key] = total
        return total

    return visit(root, 0)


# documents parsed in this process, by their text (most recent last): a test suite or a
# sweep reads the same few scenario and map files hundreds of times, and the pure-Python
# loader (the limits need its composer) takes milliseconds per file; a copy is handed
# out, so a caller may edit what it gets
_PARSED: OrderedDict[str, object] = OrderedDict()
PARSED_CACHE_SIZE = 64


def load_yaml_text(text: str, path: Path) -> object:
    """Parse one YAML document; every syntax problem and limit is an InputError."""
    if text not in _PARSED:
        _PARSED[text] = _parse(text, path)
        while len(_PARSED) > PARSED_CACHE_SIZE:
            _PARSED.popitem(last=False)
    _PARSED.move_to_end(text)
    return copy.deepcopy(_PARSED[text])


def _parse(text: str, path: Path) -> object:
    try:
        return yaml.load(text, Loader=LimitedLoader)
    except _LimitError as exc:
        raise InputError(path, None, f"YAML refused: {exc}") from None
    except yaml.MarkedYAMLError as exc:
        raise InputError(path, None, _problem(exc)) from None
    except (yaml.YAMLError, ComposerError) as exc:
        raise InputError(path, None, f"malformed YAML: {exc}") from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise InputError(path, None, f"malformed YAML: {exc}") from None
    except RecursionError:
        raise InputError(path, None, f"YAML refused: nested more than {MAX_NESTING} levels "
                         "deep") from None


def _problem(exc: yaml.MarkedYAMLError) -> str:
    """One-line description of a YAML syntax error with a 1-based line and column."""
    mark = exc.problem_mark or exc.context_mark
    problem = exc.problem or exc.context or "syntax error"
    if mark is None:
        return f"malformed YAML: {problem}"
    return f"malformed YAML at line {mark.line + 1}, column {mark.column + 1}: {problem}"
