"""Parameter grids of a comparison: controller variants (a controller and some of its options).

A grid entry is ``controller:option=v1,v2,...`` (the command line's ``--grid``); several entries for
the same controller multiply (cartesian product), and a controller named without a grid runs with
its defaults. Values are read as ``--set`` values are (Python literals where possible, else text) and
checked by building the controller's config, so a bad option fails before any episode runs.

>>> grid = grid_from_entries(["dirigid:s_s=0.4,0.6", "dirigid:k_g=2,4"])
>>> [v.label for v in variants(["zero"], grid)]                         # doctest: +SKIP
['zero', 'dirigid[k_g=2,s_s=0.4]', 'dirigid[k_g=4,s_s=0.4]', 'dirigid[k_g=2,s_s=0.6]', 'dirigid[k_g=4,s_s=0.6]']
"""

from __future__ import annotations

import ast
import dataclasses
import itertools
import json
from collections.abc import Iterable, Mapping, Sequence

Grid = Mapping[str, Mapping[str, Sequence]]  # controller -> option -> the values it takes


@dataclasses.dataclass(frozen=True)
class Variant:
    """A controller and the options it runs with (``controllers.make(controller, **dict(options))``).

    ``options`` are ``(name, value)`` pairs sorted by name, each value as the controller's config
    holds it (``k_g=2`` is kept as ``2.0``): two spellings of one setting are one variant.
    """

    controller: str
    options: tuple[tuple[str, object], ...] = ()

    @property
    def label(self) -> str:
        """``"dirigid[k_g=2,s_s=0.4]"``; the bare name without options (the plots' legends, tables)."""
        if not self.options:
            return self.controller
        return f"{self.controller}[{','.join(f'{k}={format_value(v)}' for k, v in self.options)}]"

    @property
    def key(self) -> str:
        """The options as canonical JSON (the ``options`` column, and the resume key)."""
        return options_json(dict(self.options))


def options_json(options: Mapping[str, object]) -> str:
    """``{"s_s": 0.4, "k_g": 2.0}`` -> ``'{"k_g": 2.0, "s_s": 0.4}'`` (keys sorted, tuples as lists)."""
    return json.dumps(dict(options), sort_keys=True, default=str)


def row_options(row: Mapping) -> dict:
    """The options of a results row (its ``options`` JSON; ``{}`` for rows written before grids)."""
    text = row.get("options") or ""
    return json.loads(text) if text else {}


def row_key(row: Mapping) -> str:
    """A row's options as :attr:`Variant.key` spells them (the JSON read back and written again, so
    that tuples, read back as lists, match)."""
    return options_json(row_options(row))


def row_label(row: Mapping) -> str:
    """A row's variant label (its controller's name for rows written before grids)."""
    return row.get("variant") or row["controller"]


# -- values -------------------------------------------------------------------------------------------


def parse_value(text: str):
    """``"0.6"`` -> ``0.6``, ``"(1, 2)"`` -> ``(1, 2)``, ``"nan"`` -> ``nan``, ``"cone"`` -> ``"cone"``:
    a Python literal where it reads as one, else the text itself (the rule of ``--set``)."""
    text = text.strip()
    if text.lower() in ("nan", "inf", "+inf", "-inf"):  # floats that literal_eval does not read
        return float(text)
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def format_value(value) -> str:
    """A value as a label shows it: floats in at most 12 significant digits (``2.0`` -> ``"2"``)."""
    if isinstance(value, float):
        return f"{value:.12g}"
    if isinstance(value, (list, tuple)):
        return "(" + ",".join(format_value(v) for v in value) + ")"
    return str(value)


def split_values(text: str) -> list[str]:
    """``"0.4,(1, 2),'a,b'"`` -> ``["0.4", "(1, 2)", "'a,b'"]``: the commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


# -- grids --------------------------------------------------------------------------------------------


def parse_grid_entry(text: str) -> tuple[str, str, list]:
    """``"dirigid:s_s=0.4,0.6"`` -> ``("dirigid", "s_s", [0.4, 0.6])``; ``ValueError`` saying the form."""
    form = "expects controller:option=v1,v2,... (e.g. dirigid:s_s=0.4,0.6)"
    controller, colon, rest = text.partition(":")
    option, equals, values = rest.partition("=")
    if not (colon and equals and controller.strip() and option.strip()):
        raise ValueError(f"--grid {form}, got {text!r}")
    parts = split_values(values)
    if any(not p for p in parts):
        raise ValueError(f"--grid {text!r}: an empty value ({form})")
    return controller.strip(), option.strip(), [parse_value(p) for p in parts]


def grid_from_entries(entries: Iterable[str]) -> dict[str, dict[str, list]]:
    """``--grid`` entries -> ``{controller: {option: values}}``; an option given twice for one
    controller is a ``ValueError`` (which of the two lists was meant is not ours to guess)."""
    grid: dict[str, dict[str, list]] = {}
    for entry in entries:
        controller, option, values = parse_grid_entry(entry)
        options = grid.setdefault(controller, {})
        if option in options:
            raise ValueError(f"--grid {controller}:{option} given twice; list all its values in one entry")
        options[option] = values
    return grid


def variants(controllers: Sequence[str], grid: Grid | None = None) -> list[Variant]:
    """The variants to run: each of ``controllers`` with its defaults, unless ``grid`` sweeps it,
    then one per combination of its options (the last option varying fastest); the grid's other
    controllers follow. Every combination is checked by building the controller's config
    (``ValueError`` naming the unknown controller, the bad option or value)."""
    import controllers as registry

    grid = grid or {}
    out = []
    for name in dict.fromkeys([*controllers, *grid]):
        options = grid.get(name, {})
        for values in itertools.product(*options.values()):
            chosen = dict(zip(options, values, strict=True))
            config = registry.make_config(name, **chosen)
            # The config's own values: a grid of 2 and 2.0 is one variant, and the label shows what ran.
            out.append(Variant(name, tuple(sorted((k, getattr(config, k)) for k in chosen))))
    # One of each (a grid may name a default twice); by key, since a value need not be hashable.
    return list({(v.controller, v.key): v for v in out}.values())


def option_names(items: Iterable[Variant]) -> tuple[str, ...]:
    """The options any of ``items`` sets, sorted: the swept columns of ``results.csv``."""
    return tuple(sorted({k for v in items for k, _ in v.options}))
