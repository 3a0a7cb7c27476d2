"""Figures the docs quote from a sweep, each with the table it comes from, checked
against that table (`tests/test_doc_citations.py`).

The syntax is an ordinary markdown link whose text is the quoted figure and whose
target is the committed CSV, a row selection and the columns, in order:

    [+3.7 % [-2.3, 9.8]](results/baselines_office_occlusion10/tables/primary.csv#method=shared&cols=inc_pct,inc_pct_low,inc_pct_high)

* the path is relative to the markdown file, as any link;
* `key=value` pairs select rows (every pair must match; values compare as text, so
  `n_robots=4`, `actions=sampled`); `key*=text` matches where the value contains the
  text (`condition*=comm.delay=5`: every cell of the grid with that delay);
* `cols=` names one column per number in the link text, in order. A column `min:c`,
  `max:c`, `mean:c` or `count:c` aggregates over all the selected rows (e.g. the
  paper's own statistic, the maximum over seeds); a plain column needs exactly one row;
* each number of the link text is compared with its column rounded to the decimals the
  text shows (`9.8` matches 9.75 to 9.85); `%`, `+`, units and words around the numbers
  are free text, so a link may read "[ISM-Shared +3.7 %](...)".

Renders as a link: a reader clicks the figure and lands on its table.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

# [text](path.csv#query), the text may hold one level of balanced brackets: [x [a, b]]
LINK = re.compile(r"\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\(([^()\s]+\.csv)#([^()\s]+)\)")
NUMBER = re.compile(r"(?<![\w.])[-+−]?\d+(?:,\d{3})*(?:\.\d+)?")
AGGREGATES: dict[str, Callable[[list[float]], float]] = {
    "min": min,
    "max": max,
    "mean": lambda v: sum(v) / len(v),
    "count": len,
}


@dataclass
class Citation:
    doc: Path
    line: int
    text: str
    table: Path
    where: dict[str, str]
    cols: list[str]

    def __str__(self) -> str:
        return f"{self.doc}:{self.line}: [{self.text}]({self.table.name}#...)"


def citations(doc: Path) -> list[Citation]:
    out = []
    for i, line in enumerate(Path(doc).read_text().splitlines(), 1):
        for m in LINK.finditer(line):
            text, path, query = m.groups()
            pairs = [p.split("=", 1) for p in unquote(query).split("&") if p]
            where = {k: v for k, v in pairs if k != "cols"}
            cols = next((v.split(",") for k, v in pairs if k == "cols"), [])
            out.append(Citation(Path(doc), i, text, (Path(doc).parent / path), where, cols))
    return out


def numbers(text: str) -> list[tuple[float, int]]:
    """The numbers of a link text with their decimals shown: "+3.7 % [-2.3, 9.8]" ->
    [(3.7, 1), (-2.3, 1), (9.8, 1)]. Thousands separators are read as such."""
    out = []
    for m in NUMBER.finditer(text):
        s = m.group().replace("−", "-").replace(",", "")
        decimals = len(s.split(".")[1]) if "." in s else 0
        out.append((float(s), decimals))
    return out


def _rows(table: Path) -> list[dict]:
    with open(table, newline="") as f:
        return list(csv.DictReader(f))


def _matches(row: dict, key: str, value: str) -> bool:
    if key.endswith("*"):
        return value in (row.get(key[:-1]) or "")
    return row.get(key) == value


def values(c: Citation) -> list[float]:
    """The cited columns' values from the table (ValueError naming what is wrong)."""
    if not c.table.is_file():
        raise ValueError(f"no table {c.table}")
    if not c.cols:
        raise ValueError("the link names no cols=")
    rows = [r for r in _rows(c.table) if all(_matches(r, k, v) for k, v in c.where.items())]
    if not rows:
        raise ValueError(f"no row of {c.table} has {c.where}")
    out = []
    for col in c.cols:
        m = re.fullmatch(r"(min|max|mean|count):(\w+)", col)
        name = m.group(2) if m else col
        if name not in rows[0]:
            raise ValueError(f"{c.table} has no column {name!r}")
        if m:
            out.append(float(AGGREGATES[m.group(1)]([float(r[name]) for r in rows])))
        elif len(rows) != 1:
            raise ValueError(f"{len(rows)} rows of {c.table} have {c.where}: select one, or aggregate")
        else:
            out.append(float(rows[0][name]) if rows[0][name] != "" else math.nan)
    return out


def check(c: Citation) -> str | None:
    """None when every number of the link text is its column, rounded as shown; else
    what differs."""
    try:
        got = values(c)
    except ValueError as exc:
        return f"{c}: {exc}"
    shown = numbers(c.text)
    if len(shown) != len(got):
        return f"{c}: {len(shown)} number(s) in the text, {len(c.cols)} column(s) cited"
    for (x, d), v, col in zip(shown, got, c.cols):
        if not math.isfinite(v) or abs(v - x) > 0.5 * 10**-d + 1e-9:
            return f"{c}: {col} is {v:.{d + 2}f} in the table, the text says {x:.{d}f}"
    return None


def cite(table: str, query: str, fmt: str = "{:.1f}") -> str:
    """The values a citation would check, formatted (for writing the docs)."""
    c = Citation(Path("."), 0, "", Path(table), *_parse(query))
    return ", ".join(fmt.format(v) for v in values(c))


def _parse(query: str):
    pairs = [p.split("=", 1) for p in query.split("&") if p]
    return {k: v for k, v in pairs if k != "cols"}, next((v.split(",") for k, v in pairs if k == "cols"), [])


if __name__ == "__main__":  # python -m ism_lab.report.citations TABLE 'key=v&cols=a,b'
    import sys

    print(cite(sys.argv[1], sys.argv[2], *(sys.argv[3:4] or [])))
