"""How a report writes a number and a number with its interval (one home for both, so the
report's sections and its primary endpoint read alike)."""

from __future__ import annotations

import math


def f(x, nd: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{nd}f}"


def ci(row: dict, key: str, nd: int = 1) -> str:
    v, lo, hi, n = row.get(key), row.get(f"{key}_low"), row.get(f"{key}_high"), row.get(f"{key}_n")
    if v is None or not math.isfinite(v):
        return "—"
    if not n or n < 2:
        return f(v, nd)
    if lo is None or not math.isfinite(lo):
        return f"{f(v, nd)} [no finite interval]"
    return f"{f(v, nd)} [{f(lo, nd)}, {f(hi, nd)}]"
