"""The verb table: dispatch and ``wavego --help`` come from one list and agree."""

from __future__ import annotations

import importlib

import pytest

from wavego.cli.main import USAGE, VERB_LIST, VERBS, main


def test_every_verb_is_in_the_help_and_the_dispatch_table() -> None:
    for verb in VERB_LIST:
        assert f"  {verb.words} " in USAGE
        assert VERBS[verb.key] == verb.module
    assert set(VERBS.values()) == {v.module for v in VERB_LIST}


@pytest.mark.parametrize("module", sorted({v.module for v in VERB_LIST}))
def test_every_verb_module_has_a_main(module: str) -> None:
    assert callable(importlib.import_module(module).main)


def test_help_and_unknown_verb(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    assert capsys.readouterr().out.strip() == USAGE.strip()
    assert main(["nope"]) == 2
    assert "unknown verb 'nope'" in capsys.readouterr().err
