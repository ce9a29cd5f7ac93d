"""One pure conversion of a search-space mapping into a ConfigSpace space.

Values are either Hydra sweep-grammar strings (`interval(a, b)`, `tag(log, interval(a, b))`,
`int(interval(a, b))`, `choice(a, b, ...)`, `range(a, b[, step])`) or ConfigSpace-style dicts
(`{type: float|int|categorical, lower, upper, log, choices}`). A dict may also say when the
parameter is active, `when: {<categorical parameter>: [values...]}` (several parameters: all
must hold): ConfigSpace's conditions, so an inactive parameter is absent from the
configuration and never reaches the task. Invalid spaces fail before any job starts, naming
the parameter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ConfigSpace import (
    AndConjunction,
    Categorical,
    CategoricalHyperparameter,
    ConfigurationSpace,
    Float,
    InCondition,
    Integer,
)
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep
from hydra.errors import HydraException


class SearchSpaceError(ValueError):
    """An invalid search space; the message names the parameter."""


def _numeric(name: str, low: Any, high: Any, log: bool, integer: bool) -> Any:
    if not isinstance(low, int | float) or not isinstance(high, int | float):
        raise SearchSpaceError(f"`{name}`: bounds must be numbers, got {low!r}, {high!r}")
    if not (math.isfinite(low) and math.isfinite(high)):
        raise SearchSpaceError(f"`{name}`: bounds must be finite numbers, got {low!r}, {high!r}")
    if low > high:
        raise SearchSpaceError(f"`{name}`: lower bound {low} > upper bound {high}")
    if log and low <= 0:
        raise SearchSpaceError(f"`{name}`: a log scale needs a lower bound > 0, got {low}")
    if low == high:
        raise SearchSpaceError(f"`{name}`: empty interval [{low}, {high}]; fix the value instead")
    if integer:
        return Integer(name, (int(low), int(high)), log=log)
    return Float(name, (float(low), float(high)), log=log)


def _categorical(name: str, choices: list[Any]) -> Any:
    if not choices:
        raise SearchSpaceError(f"`{name}`: empty choice")
    if len(set(map(repr, choices))) != len(choices):
        raise SearchSpaceError(f"`{name}`: duplicate choices in {choices}")
    return Categorical(name, choices)


def _from_grammar(name: str, text: str, parser: OverridesParser) -> Any:
    try:
        override = parser.parse_override(f"{name}={text}")
    except HydraException as err:
        raise SearchSpaceError(f"`{name}`: cannot parse {text!r}: {err}") from err
    if not override.is_sweep_override():
        raise SearchSpaceError(
            f"`{name}`: {text!r} is a fixed value, not a sweep; fix it in the config instead"
        )
    sweep: Any = override.value()
    log = "log" in sweep.tags
    if isinstance(sweep, IntervalSweep):
        integer = isinstance(sweep.start, int) and isinstance(sweep.end, int)
        return _numeric(name, sweep.start, sweep.end, log, integer)
    if isinstance(sweep, RangeSweep):
        assert sweep.start is not None and sweep.stop is not None
        return _categorical(name, list(sweep.range()))
    if isinstance(sweep, ChoiceSweep):
        return _categorical(name, list(sweep.list))
    raise SearchSpaceError(
        f"`{name}`: unsupported sweep {text!r}; use interval, tag(log, ...), choice or range"
    )


def _from_dict(name: str, spec: Mapping[str, Any]) -> Any:
    kind = spec.get("type")
    known = {"type", "lower", "upper", "log", "choices", "when"}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise SearchSpaceError(f"`{name}`: unknown key(s) {unknown}; allowed: {sorted(known)}")
    if kind in ("float", "uniform_float", "int", "uniform_int"):
        if "lower" not in spec or "upper" not in spec:
            raise SearchSpaceError(f"`{name}`: a {kind} needs `lower` and `upper`")
        return _numeric(
            name, spec["lower"], spec["upper"], bool(spec.get("log", False)), "int" in str(kind)
        )
    if kind == "categorical":
        return _categorical(name, list(spec.get("choices", [])))
    raise SearchSpaceError(f"`{name}`: unknown type {kind!r}; allowed: float, int, categorical")


def _condition(space: ConfigurationSpace, child: str, when: Any) -> Any:
    """ConfigSpace's condition for `when` (parameter -> the values that make `child` active)."""
    example = "for example `when: {algo.ent_coef: [auto]}`"
    if not isinstance(when, Mapping) or not when:
        raise SearchSpaceError(
            f"`{child}`: `when` maps parameters to the values that make it active; {example}"
        )
    clauses = []
    for parent, values in when.items():
        if parent == child or parent not in space:
            others = ", ".join(n for n in sorted(space) if n != child)
            raise SearchSpaceError(
                f"`{child}`: its condition names `{parent}`, which is not another parameter "
                f"of the search space; the others are: {others}"
            )
        hp = space[parent]
        if not isinstance(hp, CategoricalHyperparameter):
            raise SearchSpaceError(
                f"`{child}`: a condition needs a categorical parameter (a choice); `{parent}` "
                "is numeric"
            )
        wanted = list(values) if isinstance(values, list | tuple) else [values]
        unknown = [v for v in wanted if v not in hp.choices]
        if not wanted or unknown:
            raise SearchSpaceError(
                f"`{child}`: the condition on `{parent}` names {unknown or 'no values'}; "
                f"`{parent}` takes {list(hp.choices)}"
            )
        clauses.append(InCondition(space[child], hp, wanted))
    return clauses[0] if len(clauses) == 1 else AndConjunction(*clauses)


def to_configspace(params: Mapping[str, Any], seed: int) -> ConfigurationSpace:
    """The ConfigSpace space of `params` (parameter path -> sweep string or dict).

    Raises:
        SearchSpaceError: naming the parameter, for an unparsable or invalid entry.
    """
    parser = OverridesParser.create()
    space = ConfigurationSpace(seed=seed)
    conditions: dict[str, Any] = {}
    for name in sorted(params):
        spec = params[name]
        if isinstance(spec, Mapping) and "when" in spec:
            conditions[name] = spec["when"]
            spec = {k: v for k, v in spec.items() if k != "when"}
        if isinstance(spec, str):
            space.add(_from_grammar(name, spec, parser))
        elif isinstance(spec, Mapping):
            space.add(_from_dict(name, spec))
        elif isinstance(spec, list | tuple):
            space.add(_categorical(name, list(spec)))
        else:
            raise SearchSpaceError(f"`{name}`: expected a sweep string or a mapping, got {spec!r}")
    if not list(space.values()):
        raise SearchSpaceError(
            "empty search space: give at least one parameter in hydra.sweeper.params"
        )
    for child, when in conditions.items():
        try:
            space.add(_condition(space, child, when))
        except (ValueError, TypeError) as err:  # ConfigSpace's own refusals: a cycle, say
            if isinstance(err, SearchSpaceError):
                raise
            raise SearchSpaceError(f"`{child}`: its condition is refused: {err}") from err
    return space
