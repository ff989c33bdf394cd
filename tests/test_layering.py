"""No import from a lower layer of `wavego` to a higher one, nor between siblings of a layer.

Every module's source is parsed (nothing is imported) and every import in it is collected —
module-level, inside functions and under ``if TYPE_CHECKING:`` alike, since a function-level
import is a dependency all the same (it only hides a loop until the function runs). Each
module maps to its package (``wavego.eval.closed_loop`` → ``eval``, ``wavego.types`` →
``types``); an import may go to its own package or to a package of a lower layer, never up
and never sideways.

The layers, lowest first — why each sits where it does:

* foundation: the contracts and helpers every package may use (stdlib + numpy only);
* executor: robot-agnostic, imports only the foundation (it must run on a robot computer,
  tests/executor/test_standalone.py);
* reasoner, sim: each builds on the executor's protocols, neither knows the other;
* predictor: learns from the simulator's data, reads the reasoner's task state;
* baselines, risk: the other learned models (baselines on the predictor's encoders; the risk
  model on the simulator's ground truth);
* assembly: names → configured objects, so it sees every package it builds from;
* eval, faults: run what the assembly builds (the runner and benchmark; the fault matrix);
* calibrate, ecosystem: the risk-artifact pipeline, whose threshold sweep runs the closed-loop
  runner; the bridges to other tools (hub, LeRobot, video, rerun), which read run folders;
* cli: the verbs; the package root (`wavego/__init__.py`, the lazy public API) above all.
"""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

import wavego

SRC = Path(wavego.__file__).parent
ROOT = "__root__"  # wavego/__init__.py itself

LAYERS: tuple[frozenset[str], ...] = tuple(frozenset(g) for g in (
    {"errors", "_atomic", "_angles", "_json", "_lifetime", "_numba", "_ranking", "paths"},
    {"robot_spec"},
    {"types"},
    {"executor", "route"},
    {"reasoner", "sim"},
    {"teach"},
    {"predictor"},
    {"baselines", "risk"},
    {"assembly"},
    {"eval", "faults"},
    {"calibrate", "deploy", "ecosystem"},
    {"cli"},
    {ROOT},
))
LEVEL: dict[str, int] = {pkg: i for i, group in enumerate(LAYERS) for pkg in group}


def _module_name(path: Path, src: Path) -> str:
    parts = list(path.relative_to(src.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package(module: str) -> str:
    """``wavego.eval.x`` → ``eval``; ``wavego`` itself → the root."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ROOT


def _is_wavego_module(dotted: str, src: Path) -> bool:
    rel = Path(*dotted.split(".")[1:])
    return (src / rel).with_suffix(".py").is_file() or (src / rel / "__init__.py").is_file()


def _imports(path: Path, src: Path) -> list[tuple[int, str]]:
    """(line, imported wavego module) of every import in the file."""
    module = _module_name(path, src)
    is_pkg = path.name == "__init__.py"
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "wavego"]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against this module's package
                anchor = module.split(".")
                anchor = anchor[: len(anchor) - node.level + (1 if is_pkg else 0)]
                base = ".".join([*anchor, *([base] if base else [])])
            if base.split(".")[0] != "wavego":
                continue
            for a in node.names:  # `from wavego import sim` imports the module wavego.sim
                sub = f"{base}.{a.name}"
                out.append((node.lineno, sub if _is_wavego_module(sub, src) else base))
    return sorted(set(out))


def violations(src: Path = SRC) -> list[str]:
    """Every import of the package tree ``src`` that goes up or sideways, one line each."""
    found = []
    for path in sorted(src.rglob("*.py")):
        src_pkg = _package(_module_name(path, src))
        where = path.relative_to(src.parent)
        for line, target in _imports(path, src):
            dst_pkg = _package(target)
            if dst_pkg == src_pkg:
                continue
            if LEVEL[dst_pkg] > LEVEL[src_pkg]:
                found.append(f"{where}:{line}: {src_pkg} → {dst_pkg} ({target}): upward")
            elif LEVEL[dst_pkg] == LEVEL[src_pkg]:
                found.append(f"{where}:{line}: {src_pkg} → {dst_pkg} ({target}): sideways")
    return found


def test_every_package_has_a_layer() -> None:
    packages = {_package(_module_name(p, SRC)) for p in SRC.rglob("*.py")}
    assert packages - set(LEVEL) == set(), "add the new package to LAYERS"
    assert set(LEVEL) - packages == set(), "LAYERS names a package that does not exist"


def test_no_import_goes_up_or_sideways() -> None:
    bad = violations()
    assert not bad, "layering violations:\n" + "\n".join(bad)


@pytest.mark.parametrize("source, expected", [
    ("from wavego.eval.closed_loop import run_episode\n", "executor → eval"),
    ("def f():\n    from wavego.sim.env import ImageNavEnv\n", "executor → sim"),
    ("import wavego.reasoner\n", "executor → reasoner"),
    ("from wavego import sim\n", "executor → sim"),
    ("from wavego import Runtime\n", "executor → __root__"),
])
def test_the_check_catches_a_planted_upward_import(tmp_path: Path, source: str,
                                                   expected: str) -> None:
    """The walker sees function-level and ``from wavego import`` forms too (planted in a copy
    of the source tree, never in the tree itself)."""
    copy = tmp_path / "wavego"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "executor" / "_planted.py").write_text(source)
    assert any(expected in v for v in violations(copy))
