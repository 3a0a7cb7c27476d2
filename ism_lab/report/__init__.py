"""The report of a sweep's output folder (`ism-lab reproduce`, `--report-only`): the
paper's Table I and Table II beside statistics over seeds that hold up, its Fig. 3 and
Fig. 4, and CSV / JSON of every number with the run folder it came from.

    data.py      the numbers, read back from the run folders; the paper's own numbers
    stats.py     t and Welch intervals, Holm, interquartile mean, % increase
    primary.py   the declared primary endpoint, Holm-corrected: the report's lead
    cells.py     a number and a number with its interval, as the report writes them
    tables.py    Table I, Table II, the claim checked (rows of plain values)
    figures.py   Fig. 3 and Fig. 4
    conditions.py  the evaluation conditions: tables, layout transfer, score against drop rate
    markdown.py  REPORT.md as text
    write.py     write_report(out): all of it into the output folder
    compare.py   two sweeps' policies under the same conditions (ism-lab compare)
    training_curve.py  one run's training curve (SPEC 7, the paper's Fig. 3)
"""
