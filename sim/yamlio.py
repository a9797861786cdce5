"""YAML loading that keeps line numbers, and field checks that name them.

Safe load only. `load_yaml` returns the plain data and a map from each key path to
its 1-based line, so a later schema or meaning check can report
``file:line: field 'targets[2].target_m': ...``. `YamlDoc` / `YamlValue` wrap the
two for checks that raise `ConfigError` naming the file, line, field and the
valid choices. Generic: used for the plan, the robot config and the console's
tables.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from sim.errors import ConfigError

KeyPath = tuple[str | int, ...]

_MISSING: Any = object()


def field_name(keys: KeyPath) -> str:
    """Dotted field name of a key path, e.g. ``targets[2].target_m``.

    Args:
        keys: path of mapping keys (str) and sequence indices (int).

    Returns:
        The field name; "" for the document root.
    """
    out = ""
    for k in keys:
        if isinstance(k, int):
            out += f"[{k}]"
        else:
            out += f".{k}" if out else str(k)
    return out


def _walk(node: yaml.Node, keys: KeyPath, lines: dict[KeyPath, int], source: str) -> None:
    lines[keys] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = str(key_node.value) if isinstance(key_node, yaml.ScalarNode) else repr(key_node)
            if key == "<<":
                continue  # merge keys: their content is reported at the merged mapping
            if key in seen:
                raise ConfigError(
                    f"duplicate key '{key}' (first on line {seen[key]})",
                    path=source,
                    line=key_node.start_mark.line + 1,
                    field=field_name((*keys, key)),
                )
            seen[key] = key_node.start_mark.line + 1
            _walk(value_node, (*keys, key), lines, source)
            lines[(*keys, key)] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _walk(item, (*keys, i), lines, source)


def parse_yaml(text: str, source: str = "<string>") -> tuple[Any, dict[KeyPath, int]]:
    """Safe-load one YAML document and record the line of every key path.

    Args:
        text: the YAML text.
        source: name used in error messages (usually the file path).

    Returns:
        (data, lines): the loaded data (None for an empty document) and a dict from
        key path to 1-based line.

    Raises:
        ConfigError: on malformed YAML (with the parser's line) or a duplicate key.
    """
    try:
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
            lines: dict[KeyPath, int] = {}
            if node is None:
                return None, lines
            _walk(node, (), lines, source)
            data = loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = None if mark is None else mark.line + 1
        problem = exc.problem or exc.context or "malformed YAML"
        raise ConfigError(f"malformed YAML: {problem}", path=source, line=line) from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML: {exc}", path=source) from exc
    return data, lines


def load_yaml(path: str | Path) -> tuple[Any, dict[KeyPath, int]]:
    """Safe-load a YAML file and record the line of every key path.

    Args:
        path: the file.

    Returns:
        (data, lines) as `parse_yaml`.

    Raises:
        ConfigError: if the file cannot be read or is not valid YAML.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror or exc}", path=path) from exc
    return parse_yaml(text, str(path))


@dataclass(frozen=True)
class YamlDoc:
    """A loaded YAML document with its line map.

    Attributes:
        source: file path (or "<string>") for messages.
        data: the loaded data.
        lines: key path -> 1-based line.
    """

    source: str
    data: Any
    lines: Mapping[KeyPath, int]

    @classmethod
    def from_file(cls, path: str | Path) -> YamlDoc:
        """Load a file (see `load_yaml`)."""
        data, lines = load_yaml(path)
        return cls(str(path), data, lines)

    @classmethod
    def from_text(cls, text: str, source: str = "<string>") -> YamlDoc:
        """Parse text (see `parse_yaml`)."""
        data, lines = parse_yaml(text, source)
        return cls(source, data, lines)

    def line_of(self, keys: KeyPath) -> int | None:
        """Line of a key path, or of its nearest ancestor that exists."""
        while True:
            if keys in self.lines:
                return self.lines[keys]
            if not keys:
                return None
            keys = keys[:-1]

    def root(self) -> YamlValue:
        """The document root as a `YamlValue`."""
        return YamlValue(self, (), self.data)


def _choices(choices: Iterable[object]) -> str:
    return ", ".join(repr(c) if isinstance(c, str) else str(c) for c in choices)


@dataclass(frozen=True)
class YamlValue:
    """One value of a `YamlDoc`, with checks that raise `ConfigError` naming it.

    Attributes:
        doc: the document.
        keys: key path of this value.
        value: the loaded value.
    """

    doc: YamlDoc
    keys: KeyPath
    value: Any

    @property
    def field(self) -> str:
        return field_name(self.keys)

    @property
    def line(self) -> int | None:
        return self.doc.line_of(self.keys)

    def error(self, message: str) -> ConfigError:
        """A `ConfigError` at this value (file, line, field)."""
        return ConfigError(message, path=self.doc.source, line=self.line, field=self.field or None)

    # -- containers ---------------------------------------------------------------

    def mapping(self, allowed: Iterable[str] | None = None) -> YamlValue:
        """Require a mapping; with `allowed`, reject unknown keys listing the valid ones."""
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {_type_name(self.value)}")
        if allowed is not None:
            allowed = list(allowed)
            for key in self.value:
                if key not in allowed:
                    child = YamlValue(self.doc, (*self.keys, str(key)), self.value[key])
                    raise child.error(f"unknown key '{key}'; valid keys: {_choices(allowed)}")
        return self

    def has(self, key: str) -> bool:
        return isinstance(self.value, dict) and key in self.value

    def key(self, key: str, default: Any = _MISSING) -> YamlValue:
        """The value under `key` of this mapping.

        Args:
            key: the key.
            default: returned (wrapped) when the key is absent; without it a missing
                key is an error.

        Raises:
            ConfigError: if this is not a mapping or the key is missing.
        """
        self.mapping()
        if key not in self.value:
            if default is not _MISSING:
                return YamlValue(self.doc, (*self.keys, key), default)
            present = _choices(self.value) or "none"
            raise ConfigError(
                f"missing key '{key}' (keys present: {present})",
                path=self.doc.source,
                line=self.line,
                field=field_name((*self.keys, key)),
            )
        return YamlValue(self.doc, (*self.keys, key), self.value[key])

    def sequence(self, min_len: int = 0) -> list[YamlValue]:
        """Require a list (of at least `min_len` items) and return its items."""
        if not isinstance(self.value, list):
            raise self.error(f"expected a list, got {_type_name(self.value)}")
        if len(self.value) < min_len:
            raise self.error(f"expected at least {min_len} item(s), got {len(self.value)}")
        return [YamlValue(self.doc, (*self.keys, i), v) for i, v in enumerate(self.value)]

    # -- scalars ------------------------------------------------------------------

    def number(
        self,
        *,
        min_value: float | None = None,
        max_value: float | None = None,
        positive: bool = False,
    ) -> float:
        """Require a finite real number, optionally within bounds."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(f"expected a number, got {_type_name(v)}")
        x = float(v)
        if not math.isfinite(x):
            raise self.error(f"expected a finite number, got {x}")
        if positive and x <= 0:
            raise self.error(f"expected a positive number, got {x}")
        if min_value is not None and x < min_value:
            raise self.error(f"expected >= {min_value}, got {x}")
        if max_value is not None and x > max_value:
            raise self.error(f"expected <= {max_value}, got {x}")
        return x

    def integer(self, *, min_value: int | None = None, max_value: int | None = None) -> int:
        """Require an integer, optionally within bounds."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f"expected an integer, got {_type_name(v)}")
        if min_value is not None and v < min_value:
            raise self.error(f"expected >= {min_value}, got {v}")
        if max_value is not None and v > max_value:
            raise self.error(f"expected <= {max_value}, got {v}")
        return v

    def string(self, *, nonempty: bool = True) -> str:
        """Require a string (non-empty by default)."""
        if not isinstance(self.value, str):
            raise self.error(f"expected a string, got {_type_name(self.value)}")
        if nonempty and not self.value.strip():
            raise self.error("expected a non-empty string")
        return self.value

    def boolean(self) -> bool:
        """Require true/false."""
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {_type_name(self.value)}")
        return self.value

    def choice(self, choices: Sequence[str]) -> str:
        """Require one of a closed set of strings; the error lists them."""
        if not isinstance(self.value, str) or self.value not in choices:
            raise self.error(f"expected one of {_choices(choices)}, got {self.value!r}")
        return self.value

    def vector(self, n: int) -> npt.NDArray[np.float64]:
        """Require a list of `n` finite numbers.

        Returns:
            (n,) float64 array.
        """
        if not isinstance(self.value, list):
            raise self.error(f"expected a list of {n} numbers, got {_type_name(self.value)}")
        if len(self.value) != n:
            raise self.error(f"expected {n} numbers, got {len(self.value)}")
        return np.array([item.number() for item in self.sequence()], dtype=np.float64)


def _type_name(v: object) -> str:
    if v is None:
        return "nothing (null)"
    if isinstance(v, bool):
        return f"a boolean ({v})"
    if isinstance(v, (int, float)):
        return f"a number ({v})"
    if isinstance(v, str):
        return f"a string ({v!r})"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "a mapping"
    return type(v).__name__
