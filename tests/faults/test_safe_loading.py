"""Safe loading: nothing in the package can unpickle or execute what it reads from disk.

An AST scan of every module under src/wavego: no pickle-family import (pickle, dill,
joblib, shelve, marshal, cloudpickle), no ``torch.load`` / ``torch.jit.load`` (however
imported), no ``np.load`` (it can unpickle with allow_pickle; only safetensors and JSON are
read), no ``yaml.load``, no ``eval`` / ``exec``. The scan is tested against a planted file.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "wavego"
BANNED_MODULES = {"pickle", "cPickle", "_pickle", "dill", "joblib", "shelve", "marshal",
                  "cloudpickle"}
BANNED_CALLS = {("torch", "load"), ("torch.jit", "load"), ("np", "load"), ("numpy", "load"),
                ("yaml", "load"), ("yaml", "unsafe_load")}
BANNED_NAMES = {"eval", "exec"}


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def violations(source: str, name: str) -> list[str]:
    """Every banned import or call in ``source``, as 'file:line: what'."""
    found = []
    tree = ast.parse(source, name)
    imported: dict[str, str] = {}  # local name -> "module.attr" for from-imports
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in BANNED_MODULES:
                    found.append(f"{name}:{node.lineno}: import {alias.name}")
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module.split(".")[0] in BANNED_MODULES:
                found.append(f"{name}:{node.lineno}: from {node.module} import")
            for alias in node.names:
                imported[alias.asname or alias.name] = f"{node.module}.{alias.name}"
                if (node.module, alias.name) in BANNED_CALLS:
                    found.append(f"{name}:{node.lineno}: from {node.module} import {alias.name}")
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        dotted = _dotted(node.func)
        if dotted is None:
            continue
        dotted = imported.get(dotted, dotted)
        head, _, attr = dotted.rpartition(".")
        if (head, attr) in BANNED_CALLS or (not head and attr in BANNED_NAMES):
            found.append(f"{name}:{node.lineno}: call {dotted}")
    return found


def test_the_scan_finds_planted_unsafe_loads() -> None:
    planted = ("import pickle\nimport torch\nfrom numpy import load as ld\n"
               "torch.load('x.pt')\nld('a.npy', allow_pickle=True)\neval('1')\n")
    found = violations(planted, "planted.py")
    assert len(found) == 5, found


def test_the_package_never_unpickles_or_executes_files() -> None:
    modules = sorted(SRC.rglob("*.py"))
    assert len(modules) > 50
    found = [v for path in modules
             for v in violations(path.read_text(encoding="utf-8"), str(path.relative_to(SRC)))]
    assert found == []
