"""Typed rules for config values: the one way VideoDrive-v0's config, the highway adapters' and a bench profile are checked.

A :class:`Rule` says which types a value may have, a predicate on it, and in words what it must be. :func:`check`
applies a table of them (key → rule) and raises :class:`~videodrive.envs.errors.ConfigError`
``"<where>key=value is invalid: it must be <what>"`` for the first value a rule refuses. Whatever the predicate, a
rule refuses a value of another type (so a string is never a number), a bool where a number is wanted (``bool``
subclasses ``int``), and NaN or ±inf. The value a rule accepts is passed on as given: nothing is converted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from videodrive.envs.errors import ConfigError

NUMBER = (int, float)


def _always(value: Any) -> bool:
    return True


@dataclass(frozen=True)
class Rule:
    """One key's rule: the types its value may have, a predicate on it, and what it must be (for the message)."""

    types: tuple[type, ...]
    ok: Callable[[Any], bool]
    must: str

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` has one of the types (a bool only where ``bool`` is one), is finite, and passes ``ok``."""
        if isinstance(value, bool) and bool not in self.types:
            return False
        if not isinstance(value, self.types):
            return False
        if isinstance(value, float) and not math.isfinite(value):
            return False
        return bool(self.ok(value))


def check(rules: Mapping[str, Rule], config: Mapping[str, Any], where: str) -> None:
    """Raise :class:`ConfigError` ``"{where}{key}={value!r} is invalid: it must be …"`` for the first refused value."""
    for key, rule in rules.items():
        value = config[key]
        if not rule.accepts(value):
            raise ConfigError(f"{where}{key}={value!r} is invalid: it must be {rule.must}")


# ------------------------------------------------------------------ rules by kind
def integer(minimum: int) -> Rule:
    """An ``int`` (not a bool) ≥ ``minimum``."""
    return Rule((int,), lambda v: v >= minimum, f"an integer ≥ {minimum}")


def number(ok: Callable[[float], bool], must: str) -> Rule:
    """A finite ``int`` or ``float`` (not a bool) that passes ``ok``."""
    return Rule(NUMBER, ok, must)


def non_negative(must: str = "a number ≥ 0") -> Rule:
    """A finite number ≥ 0."""
    return number(lambda v: v >= 0, must)


def unit_interval(closed: bool = True) -> Rule:
    """A number in [0, 1] (``closed``) or in [0, 1)."""
    if closed:
        return number(lambda v: 0 <= v <= 1, "in [0, 1]")
    return number(lambda v: 0 <= v < 1, "in [0, 1)")


def one_of(choices: Iterable[str]) -> Rule:
    """One of the strings ``choices``."""
    choices = tuple(choices)
    return Rule((str,), lambda v: v in choices, f"one of {list(choices)}")


def of_type(types: type | tuple[type, ...], must: str, ok: Callable[[Any], bool] = _always) -> Rule:
    """A value of ``types`` (a bool only if ``bool`` is one of them) that passes ``ok``."""
    return Rule(types if isinstance(types, tuple) else (types,), ok, must)


def optional(rule: Rule) -> Rule:
    """``None``, or a value ``rule`` accepts."""
    return Rule((type(None), *rule.types), lambda v: v is None or rule.ok(v), f"None or {rule.must}")


def sequence_of(types: tuple[type, ...], item: Rule, ok: Callable[[Any], bool], must: str) -> Rule:
    """A sequence of ``types`` whose every item ``item`` accepts and which as a whole passes ``ok``."""
    return Rule(types, lambda v: all(item.accepts(x) for x in v) and ok(v), must)


def mapping_of(key: Rule, value: Rule, must: str) -> Rule:
    """A mapping whose every key ``key`` accepts and every value ``value`` accepts."""
    return Rule((Mapping,), lambda v: all(key.accepts(k) and value.accepts(x) for k, x in v.items()), must)
