"""Value transformations on a connection or a parameter, as SSP defines them
(SSP 1.0 / 2.0 section 4, "Transformation Choice", ssc:GTransformationChoice):

    linear        target = factor * source + offset            (Real / Float64 / Float32)
    map           a table of Boolean or integer values; a value the table does not name
                  passes unchanged (BooleanMapping-, IntegerMappingTransformation)
    enum          a table of enumeration item names (EnumerationMappingTransformation)

In a system TOML a connection carries one after a bar:

    "g.y -> i.u | factor=1.3 offset=50"
    "a.on -> b.enabled | map true=false false=true"
    "a.mode -> b.mode | map 1=2 2=1"
    "a.gear -> b.gear | enum Low=High High=Low"
    'a.opt -> b.opt | enum "Option 1"="Option 2"'      (an item with a space in double quotes)

The same text is what Connection prints, so TOML, SSP export and import say the same."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from typing import Any

SEPARATOR = " | "


@dataclass(frozen=True)
class Transform:
    kind: str                                  # "linear", "map" or "enum"
    factor: float = 1.0
    offset: float = 0.0
    table: tuple[tuple[Any, Any], ...] = ()    # (source, target) pairs of "map" and "enum"

    def __str__(self) -> str:
        if self.kind == "linear":
            return f"factor={_number(self.factor)} offset={_number(self.offset)}"
        return f"{self.kind} " + " ".join(f"{_word(s)}={_word(t)}" for s, t in self.table)

    def apply(self, value: Any) -> Any:
        """The transformed value (a mapping passes a value its table does not name unchanged)."""
        if self.kind == "linear":
            return self.factor * value + self.offset
        for s, t in self.table:
            if s == value and type(s) is type(value):
                return t
        return value


def _number(x: float) -> str:
    return repr(float(x))


def _word(v: Any) -> str:
    """A table value as the text writes it: an item name with a space, a quote, '=' or a backslash in
    double quotes (Reference-FMUs' items are "Option 1", "Option 2")."""
    if isinstance(v, bool):
        return "true" if v else "false"
    text = str(v)
    if text and not _NEEDS_QUOTES.search(text):
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


_NEEDS_QUOTES = re.compile(r'[\s"=\\]')
_ITEM = r'(?:"((?:[^"\\]|\\.)*)"|([^\s"=]+))'
_ENUM_PAIR = re.compile(rf"\s*{_ITEM}={_ITEM}(?=\s|$)")


def enum_word(name: str) -> str:
    """An enumeration item's name as the text after a connection's bar writes it."""
    return _word(name)


def _enum_pairs(text: str, where: str, problems: list[str]) -> list[tuple[str, str]] | None:
    """The source=target pairs of an enumeration mapping, an item in double quotes when it has to be."""
    pairs, at = [], 0
    while text[at:].strip():
        m = _ENUM_PAIR.match(text, at)
        if m is None:
            problems.append(f"{where}: '{text[at:].split()[0]}' is not source=target")
            return None
        s = m[2] if m[2] is not None else re.sub(r"\\(.)", r"\1", m[1])
        t = m[4] if m[4] is not None else re.sub(r"\\(.)", r"\1", m[3])
        pairs.append((s, t))
        at = m.end()
    return pairs


def _scalar(text: str, where: str, problems: list[str]) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        problems.append(f"{where}: '{text}' is not a number, true or false")
        return None


def parse_transform(text: str, where: str, problems: list[str]) -> Transform | None:
    """The text after a connection's bar; None (and a problem) when it is not one of the forms."""
    words = text.split()
    if not words:
        problems.append(f"{where}: nothing after '|' (expected factor=.. offset=.., map a=b .., enum A=B ..)")
        return None
    if words[0] in ("map", "enum"):
        pairs = []
        if words[0] == "enum":
            pairs = _enum_pairs(text.strip()[len("enum"):], where, problems)
            if pairs is None:
                return None
        for w in words[1:] if words[0] == "map" else ():
            s, eq, t = w.partition("=")
            if not eq or not s or not t:
                problems.append(f"{where}: '{w}' is not source=target")
                return None
            a, b = _scalar(s, where, problems), _scalar(t, where, problems)
            if a is None or b is None or isinstance(a, float) or isinstance(b, float) or type(a) is not type(b):
                problems.append(f"{where}: map {w}: expected two integers or two Booleans")
                return None
            pairs.append((a, b))
        if len({s for s, _ in pairs}) != len(pairs):
            problems.append(f"{where}: a source value is mapped twice (SSP: mapping entries are unambiguous)")
            return None
        return Transform(words[0], table=tuple(pairs))
    values = {"factor": 1.0, "offset": 0.0}
    for w in words:
        key, eq, number = w.partition("=")
        value = _scalar(number, where, problems) if eq and key in values else None
        if value is None or isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            problems.append(f"{where}: '{w}' is not factor=NUMBER or offset=NUMBER")
            return None
        values[key] = float(value)
    return Transform("linear", values["factor"], values["offset"])


def type_problem(t: Transform, type_name: str, where: str) -> str | None:
    """Whether a transformation applies to values of an FMI type (SSP's validity rules)."""
    ok = {"linear": ("Real", "Float64", "Float32"),
          "enum": ("Enumeration",)}.get(t.kind)
    if t.kind == "map":
        kinds = {type(s) for s, _ in t.table} or {int}
        ok = ("Boolean",) if kinds == {bool} else (
            "Integer", "Enumeration", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64")
    if type_name not in ok:
        what = {"linear": "a LinearTransformation", "map": "a mapping", "enum": "an EnumerationMapping"}[t.kind]
        return f"{where}: {what} applies to {', '.join(ok)} values, not {type_name}"
    return None
