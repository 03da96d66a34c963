"""docs/cli.md is the argument parser's own text: regenerate it with `make docs`."""

from __future__ import annotations

import argparse
from pathlib import Path

from hydrolab.cli import build_parser
from hydrolab.commands._clidoc import cli_markdown

DOC = Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def test_docs_cli_matches_the_parser():
    assert DOC.read_text() == cli_markdown(), "docs/cli.md is stale: run `make docs`"


def test_every_command_and_option_is_on_the_page():
    text = DOC.read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        assert f"## hydrolab {name}\n" in text
        for a in p._actions:
            for opt in a.option_strings:
                if opt not in ("-h", "--help"):
                    assert f"`{opt}`" in text, (name, opt)


def test_generated_page_changes_with_the_parser():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub.choices["report"].add_argument("--brand-new", help="a new option, in m/s")
    assert "`--brand-new`" in cli_markdown(parser) and "a new option, in m/s" in cli_markdown(
        parser)


def _actions(parser, path=()):
    for a in parser._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                yield from _actions(sp, (*path, name))
            continue
        yield path, a


def test_every_option_has_help_with_its_default():
    """Each argument says what it is; an optional one with a default says the default."""
    missing, no_default = [], []
    for path, a in _actions(build_parser()):
        where = " ".join(path) + " " + (a.option_strings[0] if a.option_strings else a.dest)
        if not a.help:
            missing.append(where)
        elif (a.option_strings and not a.required and a.default not in (None, False, [])
              and not isinstance(a, (argparse._StoreTrueAction, argparse._VersionAction))
              and "default" not in a.help.lower()):
            no_default.append(where)
    assert not missing, f"options without help: {missing}"
    assert not no_default, f"help that does not state the default: {no_default}"


def test_help_check_catches_a_bare_option():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub.choices["report"].add_argument("--bare", type=int, default=3)
    bare = [a for _p, a in _actions(parser) if "--bare" in a.option_strings]
    assert bare and not bare[0].help
