"""What the run-folder scripts share: the command line naming a reproduction's folder, and
its (suite, method) folders in order."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path


def parse_run_args(description: str) -> argparse.Namespace:
    """``RUN [--suite S]``: a reproduction's output folder (or any folder with ``runs/``)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("run", type=Path, help="a reproduction's output folder (or one with runs/)")
    p.add_argument("--suite", default=None, help="only this suite")
    return p.parse_args()


def method_dirs(run: Path, suite: str | None = None) -> Iterator[tuple[str, Path]]:
    """(suite name, method folder) under ``run``/runs, sorted; SystemExit without runs/."""
    root = run / "runs"
    if not root.is_dir():
        raise SystemExit(f"{root}: no runs folder (expected the output of wavego reproduce)")
    for suite_dir in sorted(d for d in root.iterdir() if d.is_dir()):
        if suite is None or suite_dir.name == suite:
            for method_dir in sorted(d for d in suite_dir.iterdir() if d.is_dir()):
                yield suite_dir.name, method_dir
