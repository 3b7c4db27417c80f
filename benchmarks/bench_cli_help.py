"""How long ``mimic COMMAND --help`` takes, and which heavy libraries it loads: the settings a
command's options come from must not import torch, SciPy or MuJoCo (the packages load their
other names on first use). Prints, per command, the best wall time of a few fresh interpreters
and the heavy modules loaded.

Run: .venv/bin/python benchmarks/bench_cli_help.py [--repeats 3] [--src PATH]
(``--src``: another checkout's ``src`` folder, to compare the same commands there.)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

COMMANDS = ("train", "evaluate", "plan", "sim-throw", "simulate", "preprocess", "sweep")
HEAVY = ("torch", "scipy", "mujoco")
PROBE = """
import sys
from mimic.cli import app
sys.argv = ["mimic", {command!r}, "--help"]
try:
    app()
except SystemExit:
    pass
print("loaded:", *(m for m in {heavy!r} if m in sys.modules))
"""


def run_help(command: str, src: Path) -> tuple[float, list[str]]:
    """Wall seconds of one fresh interpreter showing ``command``'s help, and the heavy modules
    it loaded."""
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1"}
    code = PROBE.format(command=command, heavy=HEAVY)
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    seconds = time.perf_counter() - start
    return seconds, out.stdout.splitlines()[-1].split()[1:]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--src", type=Path, default=Path(__file__).resolve().parents[1] / "src")
    args = ap.parse_args()
    print(f"mimic COMMAND --help, best of {args.repeats} fresh interpreters ({args.src})")
    print(f"{'command':12s} {'wall s':>7s}  heavy modules loaded")
    for command in COMMANDS:
        runs = [run_help(command, args.src) for _ in range(args.repeats)]
        best = min(s for s, _ in runs)
        print(f"{command:12s} {best:7.2f}  {' '.join(runs[0][1]) or '-'}")


if __name__ == "__main__":
    main()
