"""The help texts are read by users: every command and subcommand opens with whole
sentences, and every option says what it does."""

import argparse

import pytest

from ism_lab.cli import build_parser


def parsers():
    """(name, parser) of `ism-lab` and every subcommand, nested ones included."""
    out, todo = [], [("ism-lab", build_parser())]
    while todo:
        name, parser = todo.pop()
        out.append((name, parser))
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                todo += [(f"{name} {sub}", p) for sub, p in action.choices.items()]
    return sorted(out)


PARSERS = parsers()


def test_every_subcommand_is_there():
    names = {name for name, _ in PARSERS}
    assert {
        "ism-lab train",
        "ism-lab eval",
        "ism-lab export-onnx",
        "ism-lab serve",
        "ism-lab reproduce",
        "ism-lab soak",
        "ism-lab bench env",
        "ism-lab bench train",
        "ism-lab bench dashboard",
    } <= names


@pytest.mark.parametrize("name, parser", PARSERS, ids=[n for n, _ in PARSERS])
def test_help_opens_with_whole_sentences_and_explains_every_option(name, parser, capsys):
    first = (parser.description or "").split("\n\n")[0].strip()
    assert first.endswith(".") and first[0].isupper(), f"{name}: description {first!r}"
    assert "ism_lab/" not in first, f"{name}: the description talks about the code, not the command"
    unexplained = [
        a.option_strings or a.dest
        for a in parser._actions
        if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)) and not a.help
    ]
    assert not unexplained, f"{name}: options without help: {unexplained}"
    with pytest.raises(SystemExit) as stop:
        parser.parse_args(["--help"])
    assert stop.value.code == 0 and capsys.readouterr().out.startswith("usage:")
