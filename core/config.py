"""Reading YAML configuration with validation that names file, key, value and the allowed range."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration value is missing or out of range; the message is one line, ready for the user."""


class Section:
    """A mapping read from YAML that remembers where it came from, so errors can say `file: key`."""

    def __init__(self, data: Any, source: str, prefix: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: {prefix or 'top level'} must be a mapping, got {type(data).__name__}")
        self.data, self.source, self.prefix = data, source, prefix

    def _key(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def fail(self, key: str, value: Any, allowed: str) -> ConfigError:
        return ConfigError(f"{self.source}: key '{self._key(key)}' = {value!r}: {allowed}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise ConfigError(f"{self.source}: missing key '{self._key(key)}'")
            return default
        return self.data[key]

    def section(self, key: str) -> Section:
        return Section(self.raw(key), self.source, self._key(key))

    def number(self, key: str, lo: float = -math.inf, hi: float = math.inf, default: Any = ...,
               lo_open: bool = False) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, value, "must be a finite number")
        if value < lo or value > hi or (lo_open and value == lo):
            left = "(" if lo_open else "["
            raise self.fail(key, value, f"allowed range {left}{lo}, {hi}]")
        return float(value)

    def integer(self, key: str, lo: int = 0, hi: int = 2**62, default: Any = ...) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, value, "must be an integer")
        if value < lo or value > hi:
            raise self.fail(key, value, f"allowed range [{lo}, {hi}]")
        return int(value)

    def string(self, key: str, choices: tuple[str, ...] | None = None, default: Any = ...) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.fail(key, value, "must be a string")
        if choices is not None and value not in choices:
            raise self.fail(key, value, f"allowed values: {', '.join(choices)}")
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, value, "must be true or false")
        return value

    def number_list(self, key: str, lo: float, hi: float, what: str = "numbers", where: str = "") -> tuple[float, ...]:
        """A non-empty list of distinct numbers in [lo, hi]; `what` names them and `where` follows the range in
        the error."""
        raw = self.raw(key)
        if not isinstance(raw, list) or not raw:
            raise self.fail(key, raw, f"must be a non-empty list of {what}")
        out = []
        for i, v in enumerate(raw):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise self.fail(f"{key}[{i}]", v, f"allowed range [{lo}, {hi}]{where}")
            out.append(float(v))
        if len(set(out)) != len(out):
            raise self.fail(key, raw, f"{what} must be distinct")
        return tuple(out)

    def vector(self, key: str, length: int) -> tuple[float, ...]:
        value = self.raw(key)
        if (not isinstance(value, list) or len(value) != length
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                           for v in value)):
            raise self.fail(key, value, f"must be a list of {length} finite numbers")
        return tuple(float(v) for v in value)

    def interval(self, key: str, lo: float = -math.inf, hi: float = math.inf) -> tuple[float, float]:
        a, b = self.vector(key, 2)
        if a > b or a < lo or b > hi:
            raise self.fail(key, [a, b], f"must be [low, high] with low <= high inside [{lo}, {hi}]")
        return a, b


def read_yaml(path: str | Path) -> Section:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        raise ConfigError(f"{path}: malformed YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if data is None:
        raise ConfigError(f"{path}: file is empty")
    return Section(data, str(path))
