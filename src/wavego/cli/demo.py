"""A short expert demo on the `id` suite that prints
its measures and writes a picture.

    wavego demo       # same as: wavego demo --n 5 --out out/demo.png
                      # (bare `wavego` runs the quick reproduction, `wavego reproduce --quick`)
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from wavego.cli import sim_expert, sim_show


def main(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(prog="wavego demo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=5, help="episodes (default 5)")
    p.add_argument("--out", type=Path, default=Path("out/demo.png"), help="picture to write")
    args = p.parse_args(list(argv))
    rc = sim_expert.main(["--suite", "id", "--n", str(args.n), "--verbose"])
    if rc == 0:
        rc = sim_show.main(["--suite", "id", "--episode", "0", "--out", str(args.out)])
    return rc
