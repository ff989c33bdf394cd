"""The executor runs on a robot computer without the simulator stack: numpy and the stdlib.

A fresh interpreter gets a meta-path finder that refuses every import outside the standard
library, numpy, and the executor's own level of `wavego` (types, errors, robot_spec, the
private helpers); MuJoCo, Gymnasium, torch and `wavego.sim` are the ones that matter. It then
imports `wavego.executor` and drives a `Runtime` for a second on the point-robot test device
(whose source is run in the same interpreter, under the same finder).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

POINTBOT = Path(__file__).with_name("pointbot.py")

# the executor's level of wavego: what `wavego.executor` may import (tests/test_layering.py)
ALLOWED_WAVEGO = ("executor", "types", "errors", "robot_spec", "_atomic", "_angles", "_json",
                  "_numba", "paths")

BLOCKER = f"""
import sys
from importlib.abc import MetaPathFinder

ALLOWED = set(sys.stdlib_module_names) | {{"numpy", "wavego"}}
ALLOWED_WAVEGO = {ALLOWED_WAVEGO!r}

class Blocker(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        parts = name.split(".")
        if parts[0] not in ALLOWED:
            raise ImportError(f"blocked: {{name}} (not stdlib, numpy or the executor level)")
        if parts[0] == "wavego" and len(parts) > 1 and parts[1] not in ALLOWED_WAVEGO:
            raise ImportError(f"blocked: {{name}} (above the executor)")
        return None

sys.meta_path.insert(0, Blocker())
"""

DRIVE = """
import runpy
import numpy as np
import wavego.executor as ex
from wavego.types import Subgoal, TaskState

bot_mod = runpy.run_path(POINTBOT)
bot = bot_mod["PointBot"]()
audit = ex.MemoryAudit()
runtime = ex.Runtime(predictor=bot_mod["ConstPredictor"]((0.4, 0.0, 0.0)),
                     risk=ex.HeuristicRiskEstimator(), selector=ex.FixedK(8),
                     goal_image=bot_mod["goal_image"](),
                     task_state=TaskState(0.0, 0.0, Subgoal.EXPLORE, 0.0, ()),
                     reasoner=None, config=ex.RuntimeConfig(), audit=audit)
ex.drive_plant(runtime, bot, 50)
assert bot.x > 0.05, bot.x
assert audit.records and runtime.counters.predictor_calls >= 1
for name in ("mujoco", "gymnasium", "torch", "scipy", "wavego.sim", "wavego.reasoner"):
    assert name not in sys.modules, name
print("ok", round(bot.x, 3), len(audit.records))
"""


def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)


def test_the_blocker_blocks() -> None:
    """The finder itself works: neither MuJoCo nor the simulator imports under it."""
    for module in ("mujoco", "gymnasium", "torch", "wavego.sim"):
        res = _run(BLOCKER + f"import {module}\n")
        assert res.returncode != 0 and f"blocked: {module}" in res.stderr, res.stderr


def test_executor_imports_and_runs_with_numpy_alone() -> None:
    res = _run(BLOCKER + f"POINTBOT = {str(POINTBOT)!r}\n" + DRIVE)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("ok ")


def test_package_root_imports_nothing_until_asked() -> None:
    """``import wavego`` loads no submodule; a public name loads only its own module."""
    code = BLOCKER + (
        "import wavego\n"
        "assert [m for m in sys.modules if m.startswith('wavego.')] == [], sys.modules\n"
        "assert wavego.Runtime is __import__('wavego.executor').executor.Runtime\n"
        "assert 'Runtime' in dir(wavego) and 'ImageNavEnv' in dir(wavego)\n"
        "print('ok')\n")
    res = _run(code)
    assert res.returncode == 0, res.stderr
