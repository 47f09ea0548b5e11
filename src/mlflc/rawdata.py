"""Raw data as users write it: YAML read within limits, values set by dotted keys, quoted briefly.

Experiment files, sweep specs and ``KEY=VALUE`` overrides are YAML; :mod:`mlflc.config` and
:mod:`mlflc.sweep` validate what this module reads.

YAML is parsed by PyYAML's safe loader (its C version when installed) with these changes:

* a key given twice in one mapping is an error naming the key and both lines (PyYAML keeps
  the last silently);
* a text may hold at most :data:`MAX_YAML_VALUES` values (scalars, lists, mappings) once its
  aliases are expanded, and nest at most :data:`MAX_YAML_DEPTH` levels deep: a few hundred
  bytes of nested aliases (an "alias bomb") otherwise expand to billions of values;
* numbers in exponent notation without a decimal point (``1e-4``, YAML 1.2) are floats, not
  the text YAML 1.1 makes of them.

Files must be regular files (not a FIFO, a device or a folder) of at most
:data:`MAX_FILE_BYTES`, checked before anything is read. A dotted key (``controller.gains[0]``)
addresses one value of the parsed data (:func:`parse_key`, :func:`set_path`). Messages quote
a bad value with :func:`short_repr`, at most :data:`MAX_QUOTE` characters of it.
"""

from __future__ import annotations

import functools
import os
import re
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml

#: Largest YAML file read, bytes (a long gait schedule is a few kB).
MAX_FILE_BYTES = 1_000_000
#: Most values (scalars, lists, mappings) a YAML text may hold once its aliases are expanded.
MAX_YAML_VALUES = 200_000
#: Deepest nesting of lists and mappings (an experiment needs 4).
MAX_YAML_DEPTH = 32
#: Most characters of a bad value quoted in a message.
MAX_QUOTE = 80

_QUOTER = reprlib.Repr()
_QUOTER.maxstring = _QUOTER.maxother = MAX_QUOTE
_QUOTER.maxlist = _QUOTER.maxdict = 6


def short_repr(value: Any, limit: int = MAX_QUOTE) -> str:
    """``repr(value)`` cut to ``limit`` characters, without building the whole repr of a big value.

    Parameters
    ----------
    value : object
        Anything.
    limit : int, optional
        Most characters of the result.

    Returns
    -------
    str
        The (abbreviated) repr, clipped as by :func:`clip`.
    """
    return clip(_QUOTER.repr(value), limit)


_PLAIN_KEY = re.compile(rf"[A-Za-z0-9_.\[\]+-]{{1,{MAX_QUOTE}}}")


def key_text(key: Any) -> str:
    """A key as a message shows it: as written when plain, else quoted and escaped (a newline in a key stays in it).

    Parameters
    ----------
    key : object
        A mapping key of a YAML document.

    Returns
    -------
    str
        The key itself, or its :func:`short_repr`.
    """
    return key if isinstance(key, str) and _PLAIN_KEY.fullmatch(key) else short_repr(key)


def clip(text: str, limit: int = 2 * MAX_QUOTE) -> str:
    """``text`` cut to ``limit`` characters, ending in ``...`` when cut.

    Parameters
    ----------
    text : str
        Any text.
    limit : int, optional
        Most characters of the result.

    Returns
    -------
    str
        ``text``, or its first ``limit`` − 3 characters and ``...``.
    """
    return text if len(text) <= limit else text[: limit - 3] + "..."


class YAMLInputError(ValueError):
    """Unreadable or refused YAML; the message says where and why, without naming the file."""


class _Refused(yaml.MarkedYAMLError):
    """YAML that parses but breaks a rule of this module."""


_MERGE_TAG = "tag:yaml.org,2002:merge"


class _BoundedLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """PyYAML's safe loader, refusing duplicate keys and documents too large or deep once expanded."""

    def construct_document(self, node):
        check_expanded_size(node)
        return super().construct_document(node)

    def construct_mapping(self, node, deep=False):
        first_line: dict = {}
        for key_node, _ in node.value:
            if key_node.tag == _MERGE_TAG:  # '<<: *base' keys may be overridden: that is their purpose
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                seen = first_line.get(key)
            except TypeError:  # an unhashable key: the base class refuses it
                continue
            if seen is not None:
                raise _Refused(
                    problem=f"duplicate key {short_repr(key)} (first given on line {seen})",
                    problem_mark=key_node.start_mark,
                )
            first_line[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


# YAML 1.2 floats with an exponent and no decimal point (1e-4, 2E+3); YAML 1.1 needs "1.0e-4".
_BoundedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _children(node) -> list:
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def check_expanded_size(root) -> None:
    """Refuse a node graph larger than :data:`MAX_YAML_VALUES` or deeper than :data:`MAX_YAML_DEPTH` once expanded.

    Aliases make the graph a DAG (or, with an alias inside its own anchor, a cycle): each node's
    expanded size is counted once, so the check takes time linear in the text, not in its expansion.

    Parameters
    ----------
    root : yaml.Node
        The composed document's root node.

    Raises
    ------
    yaml.MarkedYAMLError
        For a document too large or too deep, marked where the limit was passed.
    """
    sizes: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded values, depth)
    open_nodes: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if children_done:
            open_nodes.discard(key)
            below = [sizes[id(child)] for child in _children(node)]
            size = 1 + sum(s for s, _ in below)
            depth = 1 + max((d for _, d in below), default=0)
            if size > MAX_YAML_VALUES:
                raise _Refused(
                    problem=f"this value expands (through aliases) to more than {MAX_YAML_VALUES} values",
                    problem_mark=node.start_mark,
                )
            if depth > MAX_YAML_DEPTH:
                raise _Refused(problem=f"nested more than {MAX_YAML_DEPTH} levels deep", problem_mark=node.start_mark)
            sizes[key] = (size, depth)
        elif key in open_nodes:
            raise _Refused(problem="an alias inside its own anchor (a recursive value)", problem_mark=node.start_mark)
        elif key not in sizes:
            open_nodes.add(key)
            stack.append((node, True))
            stack.extend((child, False) for child in _children(node))


def _where(exc) -> str:
    """Line, column and problem of a YAML error, on one line (PyYAML's own text adds context lines)."""
    mark = getattr(exc, "problem_mark", None)
    problem = clip(next(iter((getattr(exc, "problem", None) or str(exc)).splitlines()), "invalid YAML"))
    if mark is not None:
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    if isinstance(exc, yaml.reader.ReaderError):
        return f"character {exc.position + 1}: {problem}"
    return problem


def parse(text: str) -> Any:
    """Parse one YAML document within the limits of this module.

    Parameters
    ----------
    text : str
        The YAML document.

    Returns
    -------
    object
        The parsed data (mappings, lists, scalars).

    Raises
    ------
    YAMLInputError
        ``YAML syntax error at line L, column C: ...``, or ``line L, column C: ...`` for a
        duplicate key, a document too large once its aliases are expanded, or too deep.
    """
    try:
        return yaml.load(text, Loader=_BoundedLoader)
    except _Refused as exc:
        raise YAMLInputError(_where(exc)) from None
    except yaml.YAMLError as exc:
        raise YAMLInputError(f"YAML syntax error at {_where(exc)}") from None
    except RecursionError:  # the pure-Python composer recurses per level
        raise YAMLInputError(f"nested more than {MAX_YAML_DEPTH} levels deep") from None


def key_line(text: str, path: list) -> int | None:
    """The line (from 1) where the YAML ``text`` writes the key at ``path`` (keys and list indices).

    None where the text does not write it plainly: the key is not there (it came from an
    override), or the way to it goes through an alias or a merge key.

    Parameters
    ----------
    text : str
        A YAML document.
    path : list of str and int
        Mapping keys and list indices from the root, as :func:`parse_key` gives them.

    Returns
    -------
    int or None
        The line of the last key on the path.
    """
    try:
        node = yaml.compose(text, Loader=_BoundedLoader)
    except yaml.YAMLError:
        return None
    line = None
    for part in path:
        if isinstance(part, int) and isinstance(node, yaml.SequenceNode) and part < len(node.value):
            node = node.value[part]
            continue
        if isinstance(part, str) and isinstance(node, yaml.MappingNode):
            pair = next((pair for pair in node.value if pair[0].value == part), None)
            if pair is not None:
                line = pair[0].start_mark.line + 1
                node = pair[1]
                continue
        return None
    return line


def read_text(path: Path) -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_FILE_BYTES`, checked before reading.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    str
        Its text.

    Raises
    ------
    YAMLInputError
        No such file, a folder, not a regular file (a FIFO, a device, a socket), too large,
        unreadable or not UTF-8.
    """
    try:
        # Non-blocking, so that opening a FIFO without a writer returns at once to be refused.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise YAMLInputError("no such file") from None
    except IsADirectoryError:
        raise YAMLInputError("is a folder, not a file") from None
    except OSError as exc:
        raise YAMLInputError(f"cannot read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise YAMLInputError("is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise YAMLInputError("is not a regular file (a FIFO, a device or a socket); give a YAML file")
        if info.st_size > MAX_FILE_BYTES:
            raise YAMLInputError(f"is {info.st_size} bytes, more than the {MAX_FILE_BYTES} a YAML file may have")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise YAMLInputError(f"cannot read ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:  # it grew after the check
        raise YAMLInputError(f"is more than the {MAX_FILE_BYTES} bytes a YAML file may have")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YAMLInputError(f"is not UTF-8 text (byte {exc.start})") from None


# ----------------------------------------------------------------------------- dotted keys

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def parse_key(key: str) -> list:
    """``controller.gains[0]`` → ``['controller', 'gains', 0]``; raises ``ValueError`` if malformed.

    Parameters
    ----------
    key : str
        A dotted key with optional list indices, as an override writes it.

    Returns
    -------
    list of str and int
        Its parts: names and indices.
    """
    return list(_key_parts(key))


# A sweep's variants set the same few keys again and again.
@functools.lru_cache(maxsize=256)
def _key_parts(key: str) -> tuple:
    parts: list = []
    for chunk in key.split("."):
        pos = 0
        if not chunk:
            raise ValueError(f"malformed key {short_repr(key)}")
        while pos < len(chunk):
            m = _TOKEN.match(chunk, pos)
            if not m or (m.group(1) and pos != 0):
                raise ValueError(f"malformed key {short_repr(key)}")
            parts.append(m.group(1) if m.group(1) else int(m.group(2)))
            pos = m.end()
    return tuple(parts)


def _own_copy(node):
    """A shallow copy of a list or mapping on the path being set: YAML aliases share them with other keys."""
    if isinstance(node, list):
        return list(node)
    return dict(node) if isinstance(node, dict) else node


def set_path(data: dict, parts: list, value, key: str) -> None:
    """Set ``data[parts...] = value``, creating mappings; list indices must exist.

    Only the value at the path changes: every list or mapping on the way is copied before it is
    changed, so a value the file shares through an alias keeps its other uses.

    Parameters
    ----------
    data : dict
        The document, changed in place.
    parts : list of str and int
        The path, as :func:`parse_key` gives it.
    value : object
        The value to set.
    key : str
        The key as written, for the messages.

    Raises
    ------
    ValueError
        An index that does not exist, or a name inside something that is not a mapping.
    """
    node = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise ValueError(f"{clip(key)}: index [{part}] does not exist")
            if last:
                node[part] = value
            else:
                node[part] = node = _own_copy(node[part])
            continue
        if not isinstance(node, dict):
            raise ValueError(f"{clip(key)}: {short_repr(part)} is not inside a mapping")
        if last:
            node[part] = value
        else:
            child = node.get(part)
            node[part] = node = {} if child is None else _own_copy(child)
