"""Where the trained artifacts live by default: the one home of these folder names.

The names are relative strings (``checkpoints/predictor`` ...): they are what configs, run
folders and collection indexes record, so a result made from any directory records the same
bytes. When a folder is *opened*, `locate` resolves a default name against the project home,
so the shipped checkpoints load whatever the working directory:

* the project home is ``$WAVEGO_HOME`` when that environment variable is set (a folder that
  holds ``checkpoints/``), else the project root: the folder holding ``pyproject.toml`` above
  this package (found from ``__file__``), else (an install without the project) the working
  directory;
* only the exact default names (`DEFAULTS`: the shipped predictor, goal head, risk artifact and
  baseline checkpoints) are resolved there. Any other path (one the user passes explicitly)
  stays as given, relative to the working directory; to name a folder that happens to be
  spelt like a default under the working directory, write ``./checkpoints/predictor`` or an
  absolute path.

The runner, the method table, the calibration pipeline and the CLI defaults all read the
names here, so renaming a folder is a one-line change. Stdlib only: any layer may use them.
"""

from __future__ import annotations

import os
from pathlib import Path

HOME_ENV = "WAVEGO_HOME"  # overrides the project home (see the module docstring)

CHECKPOINTS = "checkpoints"
PREDICTOR = f"{CHECKPOINTS}/predictor"  # the learned joint world–action predictor
GOAL_HEAD = f"{CHECKPOINTS}/goal_head"  # its terminal-event head (the goal cue)
RISK = f"{CHECKPOINTS}/risk"  # the calibrated conditional-risk model (`wavego calibrate`)
ROUTES = "cache/routes"  # recorded prior traversals (route memory), made on demand (git-ignored)
# the shipped baseline checkpoints (`method_checkpoint` of each folder of wavego.baselines;
# tests/test_paths.py checks that this lists every one)
BASELINES = ("action_only", "futurenav", "nwm_cem")


def method_checkpoint(name: str) -> str:
    """The checkpoint folder of a baseline method: ``checkpoints/<name>``."""
    return f"{CHECKPOINTS}/{name}"


# the default names `locate` resolves under the project home
DEFAULTS: frozenset[str] = frozenset(
    (PREDICTOR, GOAL_HEAD, RISK, *(method_checkpoint(n) for n in BASELINES)))


def project_home() -> Path:
    """``$WAVEGO_HOME`` if set, else the folder holding ``pyproject.toml`` above this package,
    else the working directory."""
    env = os.environ.get(HOME_ENV)
    if env:
        return Path(env).expanduser()
    for folder in Path(__file__).resolve().parents:
        if (folder / "pyproject.toml").is_file():
            return folder
    return Path.cwd()


def locate(path: str | Path) -> Path:
    """Where to open ``path``: a default name (exactly one of `DEFAULTS`) under the project
    home, any other path as given (relative to the working directory)."""
    if os.fspath(path) in DEFAULTS:
        return project_home() / os.fspath(path)
    return Path(path)
