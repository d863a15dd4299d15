"""Configuration declared once: a :class:`Key` per setting, with its type, unit, range or
choices, description and default.

The scenario's keys (:data:`flycast_ros.config.scenario.SCENARIO_KEYS`) and the node's
parameters (the fields of :class:`flycast_ros.ros.params.Settings`) are declared as keys;
their defaults, the check of each value on its own (:meth:`Key.problem`), the ROS parameter
descriptors, ``flycast_node --help`` and the docs' tables are made from them. Rules
between keys (``schedule.dt_fine`` at most ``schedule.dt_coarse``, say) stay with the code
that reads the keys.
"""

from __future__ import annotations

import inspect
import math
import re
import textwrap
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

TYPE_NAMES = {float: "float", int: "int", bool: "bool", str: "string", list: "list"}
"""The types a key may have, as tables name them. ``list`` is a list whose reader checks its
shape (a velocity [vx, vz], rows of numbers); an int is accepted for a float."""

_BOUNDS = re.compile(r"^\s*(?:([(\[])\s*(\S+)\s*,\s*(\S+)\s*([)\]])|(>=|>)\s*(\S+))\s*$")


@dataclass(frozen=True)
class Bounds:
    """An interval of numbers, ``low`` to ``high`` (None: unbounded), each end open or closed."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    @classmethod
    def parse(cls, text: str) -> Bounds:
        """Bounds written as a table shows them: ``(0, 1000]``, ``[0.5, 1]``, ``> 0``, ``>= 0``."""
        match = _BOUNDS.match(text)
        if match is None:
            raise ValueError(f"bounds {text!r}: write (a, b], [a, b], > a or >= a")
        left, low, high, right, sign, lone = match.groups()
        if sign is not None:
            return cls(float(lone), None, low_open=sign == ">")
        return cls(float(low), float(high), low_open=left == "(", high_open=right == ")")

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies inside."""
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)

    def __str__(self) -> str:
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {_short(self.low)}"
        return (f"{'(' if self.low_open else '['}{_short(self.low)}, "
                f"{_short(self.high)}{')' if self.high_open else ']'}")  # fmt: skip


@dataclass(frozen=True)
class Key:
    """One setting: ``name`` (dotted for a scenario key, ``solver.ds``), ``type`` (one of
    :data:`TYPE_NAMES`), ``default``, ``description`` (what it means, briefly), ``unit`` (SI;
    empty for a pure number or a name), ``bounds`` (:class:`Bounds` or its text), ``choices``
    (the values allowed, None among them if it may be null), ``nullable`` (null allowed; the
    description says what null means), ``non_empty`` (a string that must not be blank) and,
    for a node parameter, ``read_only`` (fixed at start-up)."""

    name: str
    type: type
    default: Any
    description: str
    unit: str = ""
    bounds: Bounds | str | None = None
    choices: tuple | None = None
    nullable: bool = False
    non_empty: bool = False
    read_only: bool = False

    def __post_init__(self) -> None:
        if self.type not in TYPE_NAMES:
            raise TypeError(f"{self.name}: type {self.type!r} is not one of {list(TYPE_NAMES)}")
        if isinstance(self.bounds, str):  # kept as Bounds from here on
            object.__setattr__(self, "bounds", Bounds.parse(self.bounds))
        problem = self.problem(self.default)
        if problem is not None:
            raise ValueError(f"{self.name}: the default {problem}")

    def problem(self, value: Any) -> str | None:
        """Why ``value`` cannot be this key's, in words that follow the key's name (None if
        it can be): its type, finiteness, bounds and choices; not its relation to other keys."""
        if self.choices is not None:
            if value in self.choices and (value is None or isinstance(value, self.type)):
                return None
            return f"{value!r} is not one of {self.choices}"
        if value is None:
            return None if self.nullable else f"must be given, not {value!r}"
        if self.type is bool:
            return None if isinstance(value, bool) else f"must be true or false, not {value!r}"
        if self.type is str:
            if not isinstance(value, str):
                return f"must be a string, not {value!r}"
            return "must not be empty" if self.non_empty and not value.strip() else None
        if self.type is list:
            return None  # its reader checks the shape and says what it must be
        return self._number_problem(value)

    def _number_problem(self, value: Any) -> str | None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"must be a number, not {value!r}"
        if not math.isfinite(value):
            return f"must be finite, not {value!r}"
        if self.type is int and value != int(value):
            return f"must be an integer, not {value!r}"
        bounds = self.bounds
        if not isinstance(bounds, Bounds) or bounds.contains(value):
            return None
        if bounds == Bounds(0.0, low_open=True):
            return f"must be positive, not {value!r}"
        if bounds == Bounds(0.0):
            return f"must not be negative, not {value!r}"
        return f"must lie in {bounds}, not {value!r}"

    def typed(self, value: Any) -> Any:
        """``value`` as the key's type where it is a number of another kind that the key takes
        (an int for a float, an integral float for an int), else ``value`` itself."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return value
        if self.type is float and isinstance(value, int):
            return float(value)
        if self.type is int and isinstance(value, float) and value.is_integer():
            return int(value)
        return value

    @property
    def type_name(self) -> str:
        """The type as tables name it (``float``, ``string or null``, ...)."""
        name = TYPE_NAMES[self.type]
        nullable = self.nullable or (self.choices is not None and None in self.choices)
        return f"{name} or null" if nullable else name

    @property
    def range_text(self) -> str:
        """The values allowed, in words: the choices, the bounds, or ``non-empty``."""
        if self.choices is not None:
            return "one of " + ", ".join(format_value(c) for c in self.choices)
        if self.bounds is not None:
            return str(self.bounds)
        return "non-empty" if self.non_empty else ""


def format_value(value: Any) -> str:
    """A value as YAML would write it (null, true, 0.0004, 7.5e-5, 1e9, [0.0, 0.0])."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        return _short(value) if "e" in text or len(text) > 8 else text
    if value == "":
        return '""'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def _short(value: float) -> str:
    """A number in at most 6 significant digits, exponents without padding (1e9, 7.5e-5)."""
    mantissa, _, exponent = f"{value:.6g}".partition("e")
    return f"{mantissa}e{int(exponent)}" if exponent else mantissa


def core_default(owner: Callable[..., Any], name: str) -> Any:
    """The default of argument ``name`` of ``owner`` (a core dataclass or function): the one
    place a default is written when the core's own constructor has it."""
    default = inspect.signature(owner).parameters[name].default
    if default is inspect.Parameter.empty:
        raise TypeError(f"{owner.__name__}({name}) has no default")
    return default


def nested_defaults(keys: Iterable[Key]) -> dict[str, Any]:
    """The defaults of dotted keys as a nested mapping: ``solver.ds`` -> ``{"solver": {"ds"}}``."""
    out: dict[str, Any] = {}
    for key in keys:
        *groups, leaf = key.name.split(".")
        node = out
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = list(key.default) if isinstance(key.default, list) else key.default
    return out


TEXT_WIDTH = 100
"""Characters a line of the plain-text help (``--help``): its prose and :func:`table`'s."""


def table(keys: Iterable[Key], columns: Sequence[str], markdown: bool, name: str = "name",
          width: int = TEXT_WIDTH) -> str:  # fmt: skip
    """The keys of ``columns`` among name (headed ``name``), type, default, unit, range,
    read-only and description: a GitHub markdown table, one row a key (names and defaults as
    code); or plain text within ``width`` characters a line, a key a paragraph: its name and
    the other columns on the first line, its description indented under it."""

    def code(text: str) -> str:
        return f"`{text}`" if markdown and text else text

    cells = {
        "name": lambda k: code(k.name),
        "type": lambda k: k.type_name,
        "default": lambda k: code(format_value(k.default)),
        "unit": lambda k: k.unit,
        "range": lambda k: k.range_text,
        "read-only": lambda k: "yes" if k.read_only else "",
        "description": lambda k: k.description,
    }
    if markdown:
        header = [name if c == "name" else c for c in columns]
        rows = [header, ["---"] * len(columns), *([cells[c](k) for c in columns] for k in keys)]
        return "\n".join("| " + " | ".join(c.replace("|", "\\|") for c in r) + " |"
                         for r in rows)  # fmt: skip
    labels = {"default": "default ", "unit": "unit ", "range": "range "}
    paragraphs = []
    for k in keys:
        facts = [labels.get(c, "") + cells[c](k) if c != "read-only" else "read-only"
                 for c in columns if c not in ("name", "description") and cells[c](k)]  # fmt: skip
        first = textwrap.fill(f"{k.name}  ({'; '.join(facts)})", width, subsequent_indent=" " * 8,
                              break_on_hyphens=False)  # fmt: skip
        about = ""
        if "description" in columns:
            about = textwrap.fill(k.description, width, initial_indent="    ",
                                  subsequent_indent="    ", break_on_hyphens=False)  # fmt: skip
        paragraphs.append("\n".join(filter(None, (first, about))))
    return "\n".join(paragraphs)
