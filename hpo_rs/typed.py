"""Mapping -> frozen dataclass, and the errors a configuration can raise.

One place for unknown-key and type errors: `from_mapping` converts a config section into its
dataclass, coercing every field by its annotation, and names the offending key (`prefix.key`)
and the allowed values when it cannot. `ConfigError` is what every check of a configuration
raises (the sweeper reads its `retryable`); `InfeasibleConfig` the one for valid values that
an environment cannot run together.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the key and what is allowed.

    The same configuration always fails the same way, so a sweeper never retries it
    (`retryable` is the generic signal the hpo-rs sweeper reads).
    """

    retryable = False


class InfeasibleConfig(ConfigError):
    """Valid values whose combination the environment cannot run (e.g. robosuite's assertions).

    A defined failure, decided before any training: recorded as infeasible, never retried.
    """


def _coerce_union(value: Any, annotation: Any, key: str) -> Any:
    options = [o for o in get_args(annotation) if o is not type(None)]
    if value is None and len(options) < len(get_args(annotation)):
        return None
    errors = []
    for option in options:
        try:
            return coerce(value, option, key)
        except ConfigError as err:
            errors.append(str(err))
    raise ConfigError(errors[0] if errors else f"`{key}`: invalid value {value!r}")


def _coerce_choice(value: Any, allowed: tuple[Any, ...], key: str) -> Any:
    if value not in allowed:
        raise ConfigError(f"`{key}` is {value!r}; allowed values: {', '.join(map(str, allowed))}")
    return value


def _coerce_tuple(value: Any, annotation: Any, key: str) -> Any:
    if not isinstance(value, list | tuple):
        raise ConfigError(f"`{key}` must be a list, got {value!r}")
    item_type = get_args(annotation)[0]
    return tuple(coerce(v, item_type, f"{key}[{i}]") for i, v in enumerate(value))


def _coerce_mapping(value: Any, annotation: Any, key: str) -> Any:
    if not isinstance(value, Mapping):
        raise ConfigError(f"`{key}` must be a mapping, got {value!r}")
    key_type, value_type = get_args(annotation)
    return types.MappingProxyType(
        {coerce(k, key_type, key): coerce(v, value_type, f"{key}.{k}") for k, v in value.items()}
    )


def _coerce_scalar(value: Any, annotation: Any, key: str) -> Any:
    if annotation is bool:
        ok = isinstance(value, bool)
        expected = "true or false"
    elif annotation is int:
        ok = isinstance(value, int | float) and not isinstance(value, bool) and value == int(value)
        expected = "an integer"
    elif annotation is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        expected = "a finite number"
    else:
        ok = isinstance(value, annotation)
        expected = f"of type {annotation.__name__}"
    if not ok:
        raise ConfigError(f"`{key}` must be {expected}, got {value!r}")
    return annotation(value)


def coerce(value: Any, annotation: Any, key: str) -> Any:
    """Convert a plain config value to `annotation`, or raise ConfigError naming `key`."""
    if annotation is Any:  # validated by its consumer (e.g. an env's own options)
        return value
    origin = get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return _coerce_union(value, annotation, key)
    if origin is Literal:
        return _coerce_choice(value, get_args(annotation), key)
    if origin is tuple:
        return _coerce_tuple(value, annotation, key)
    if origin in (Mapping, dict):
        return _coerce_mapping(value, annotation, key)
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return annotation(_coerce_choice(value, tuple(m.value for m in annotation), key))
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, Mapping):
            raise ConfigError(f"`{key}` must be a mapping, got {value!r}")
        return from_mapping(typing.cast(type[Any], annotation), value, key)
    return _coerce_scalar(value, annotation, key)


def from_mapping(cls: type[T], mapping: Mapping[str, Any], prefix: str) -> T:
    """Build the frozen dataclass `cls` from a plain mapping, rejecting unknown keys.

    Args:
        cls: a dataclass type whose fields name the allowed keys.
        mapping: plain values (as from `OmegaConf.to_container(resolve=True)`).
        prefix: the dotted config path of `mapping`, used in error messages.

    Raises:
        ConfigError: on an unknown or missing key, or a value of the wrong type.
    """
    assert dataclasses.is_dataclass(cls)
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(f'`{prefix}.{k}`' for k in unknown)}; "
            f"allowed keys: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in mapping:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"missing required key `{prefix}.{name}`")
            continue
        kwargs[name] = coerce(mapping[name], hints[name], f"{prefix}.{name}")
    return cls(**kwargs)


def require(condition: bool, message: str) -> None:
    """Refuse a config: `ConfigError(message)` unless `condition` holds."""
    if not condition:
        raise ConfigError(message)
