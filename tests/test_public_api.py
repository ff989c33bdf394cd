"""The lazy public API of `wavego`: one table, and the type checkers' view and ``__all__``
agree with it (the three are written apart, so a test keeps them together)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import wavego

INIT = Path(wavego.__file__)


def _type_checking_imports() -> dict[str, str]:
    """name -> module of the imports inside ``if TYPE_CHECKING:`` of wavego/__init__.py."""
    tree = ast.parse(INIT.read_text())
    out: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) \
                and node.test.id == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module is not None
                out.update({a.name: imp.module for a in imp.names})
    return out


def test_table_type_checking_block_and_all_agree() -> None:
    table = {name: mod for mod, names in wavego._EXPORTS.items() for name in names}
    assert _type_checking_imports() == table
    assert sorted(wavego.__all__) == sorted([*table, "__version__"])
    assert len(wavego.__all__) == len(set(wavego.__all__))


@pytest.mark.parametrize("name", sorted(n for n in wavego.__all__ if n != "__version__"))
def test_every_public_name_resolves_to_its_module(name: str) -> None:
    module = importlib.import_module(wavego._MODULE_OF[name])
    assert getattr(wavego, name) is getattr(module, name)


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = wavego.nope  # type: ignore[attr-defined]
