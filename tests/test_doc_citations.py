"""Every figure the docs quote from a sweep names its table, and reads back from it.

The docs cite with a markdown link whose text is the figure and whose target is the
committed CSV with a row and the columns (`ism_lab/report/citations.py` explains the
syntax). This test finds every such link in the files below and fails, naming file and
line, when a figure differs from its table, its table or row is gone, or the link is
malformed. The list is of files, not of figures, so a figure that moves to another page
(README's sections are moving into docs/) is still checked wherever it lands.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ism_lab.report.citations import Citation, check, citations, numbers

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
# the pages whose verdicts rest on sweeps: each must cite, not merely quote
MUST_CITE = {"RESULTS.md": 40, "BASELINES.md": 10, "COMMUNICATION.md": 5, "PLAN.md": 1}


def all_citations() -> list[Citation]:
    return [c for doc in DOCS for c in citations(doc)]


def test_every_cited_figure_reads_back_from_its_table():
    found = all_citations()
    wrong = [msg for msg in map(check, found) if msg]
    assert not wrong, f"{len(wrong)} of {len(found)} cited figures differ from their tables:\n" + "\n".join(wrong)


@pytest.mark.parametrize("name, least", MUST_CITE.items())
def test_the_result_pages_cite_their_figures(name, least):
    cited = citations(REPO / "docs" / name)
    assert len(cited) >= least, f"docs/{name} cites {len(cited)} figures from tables"


def test_the_check_fails_when_a_figure_differs(tmp_path):
    table = tmp_path / "t.csv"
    table.write_text(
        "layout,method,score,low,high\nopen,local,216.47,209.2,224.3\nopen,shared,217.2,213.3,221.1\n"
        "office,local,95.5,87.5,102.6\n"
    )
    doc = tmp_path / "doc.md"
    doc.write_text(
        "Local [216.5 [209.2, 224.3]](t.csv#layout=open&method=local&cols=score,low,high) and\n"
        "Local [216.4](t.csv#layout=open&method=local&cols=score), off by one in the last digit;\n"
        "[the best 217.2](t.csv#layout=open&cols=max:score); [2 methods](t.csv#layout=open&cols=count:score);\n"
        "[95.5](t.csv#method=nobody&cols=score); [95.5](t.csv#method=local&cols=score);\n"
        "[1.0, 2.0](t.csv#method=shared&cols=score); [1.0](t.csv#method=shared&cols=nothing)\n"
    )
    results = {c.line * 10 + i: check(c) for i, c in enumerate(citations(doc))}
    assert [k for k, v in results.items() if v is None] == [10, 32, 33]
    messages = "\n".join(v for v in results.values() if v)
    assert "score is 216.470 in the table, the text says 216.4" in messages
    assert "no row of" in messages and "2 rows of" in messages and "select one, or aggregate" in messages
    assert "2 number(s) in the text, 1 column(s) cited" in messages and "no column 'nothing'" in messages


def test_a_substring_selects_the_cells_of_a_grid(tmp_path):
    (tmp_path / "c.csv").write_text(
        'condition,score\n"comm.drop=0.0, comm.delay=5",-9.0\n'
        '"comm.drop=0.5, comm.delay=5",-2.0\n"comm.drop=0.5, comm.delay=0",-0.9\n'
    )
    doc = tmp_path / "doc.md"
    doc.write_text("[-9.0 to -2.0](c.csv#condition*=comm.delay=5&cols=min:score,max:score)\n")
    assert [check(c) for c in citations(doc)] == [None]


def test_numbers_are_read_as_shown():
    assert numbers("+3.7 % [-2.3, 9.8]") == [(3.7, 1), (-2.3, 1), (9.8, 1)]
    assert numbers("8,377 agent steps/s, 462.90 per episode") == [(8377.0, 0), (462.9, 2)]
    assert numbers("ISM-Shared −1.4 %") == [(-1.4, 1)]
