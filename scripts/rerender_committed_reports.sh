#!/usr/bin/env bash
# Rebuild every committed report under docs/results/ from its committed tables
# (ism_lab/report/from_tables.py): the config each REPORT.md names, --report-only.
set -euo pipefail
cd "$(dirname "$0")/.."
for d in docs/results docs/results/*/; do
  d=${d%/}
  [ -f "$d/tables/runs.csv" ] && [ -f "$d/REPORT.md" ] || continue
  cfg=$(grep -o 'Sweep config: `[^`]*`' "$d/REPORT.md" | head -1 | sed 's/Sweep config: `//; s/`//')
  case $cfg in */*) ;; *) cfg=static_configs/experiments/$cfg ;; esac
  .venv/bin/ism-lab reproduce --config "$cfg" --out "$d" --report-only
done
