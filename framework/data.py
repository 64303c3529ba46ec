"""Tabulated reference data: CSV files with a unit in every column header, converted to SI on load.

Format: comment lines start with ``#`` (the source goes there); the first other line is the header,
each column written ``name [unit]``; then rows of numbers. Example::

    # Martin & Moyce 1952, Phil. Trans. R. Soc. A 244, fig. 3
    T [1],Z [1]
    0.832,1.217
"""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import MpsphError, nearest

#: factor from each accepted unit to SI
UNITS = {"1": 1.0, "m": 1.0, "cm": 1e-2, "mm": 1e-3, "in": 0.0254, "ft": 0.3048, "s": 1.0, "ms": 1e-3,
         "Pa": 1.0, "kPa": 1e3, "m/s": 1.0, "cm/s": 1e-2, "kg/m^3": 1.0, "Pa s": 1.0, "1/s": 1.0}
_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*\[([^\[\]]+)\]\s*$")


@dataclass(frozen=True)
class Table:
    """Columns in SI units by name, the units they were given in, and the file's comment lines."""

    columns: dict[str, np.ndarray]
    units: dict[str, str]
    comments: tuple[str, ...]

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise MpsphError(f"no column {name!r}; {nearest(name, self.columns)}") from None


def read_table(path: str | Path) -> Table:
    """Read a CSV with ``name [unit]`` headers; values converted to SI units."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise MpsphError(f"{path}: cannot read reference data: {exc.strerror}") from None
    comments = tuple(l.lstrip("#").strip() for l in lines if l.lstrip().startswith("#"))
    body = [l for l in lines if l.strip() and not l.lstrip().startswith("#")]
    if not body:
        raise MpsphError(f"{path}: no header line 'name [unit],...'")
    rows = list(csv.reader(body))
    names, units, factors = [], {}, []
    for col in rows[0]:
        m = _HEADER.match(col)
        if not m:
            raise MpsphError(f"{path}: header column {col!r} has no unit; write it as 'name [unit]'")
        name, unit = m.group(1), m.group(2).strip()
        if unit not in UNITS:
            raise MpsphError(f"{path}: column {name!r}: unknown unit {unit!r}; {nearest(unit, UNITS)}")
        names.append(name)
        units[name] = unit
        factors.append(UNITS[unit])
    try:
        values = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float).reshape(-1, len(names))
    except ValueError as exc:
        raise MpsphError(f"{path}: a data row is not numeric or has the wrong number of columns ({exc})") from None
    return Table({n: values[:, k] * f for k, (n, f) in enumerate(zip(names, factors))}, units, comments)
