"""Property-based sessions, the long budget: many drawn sessions of both generators, perturbed.

Each session is drawn from one seed (``tests/helpers/property_sessions.py``: mimic's simulator
across its options and families, or the independent generator in its standard or paper mode,
then a rotation, dropped stretches, a forward fill or its undoing, a static net, a truncated
file, short flights, shifted stamps) and pre-processed; the property is that nothing escapes,
no file is lost, and every rejected demonstration has a known reason code (never
``internal_error``, a contained bug). Prints one row per session, the rejections by code, and
every failure with the draw that reproduces it (``draw_session(SEED)``); exits 1 on a failure.

    .venv/bin/python benchmarks/bench_property_sessions.py --sessions 60 --seed 1000
    .venv/bin/python benchmarks/bench_property_sessions.py --only 1017   # one draw again
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the draws live with the tests (tests/helpers)

from tests.helpers.property_sessions import KINDS, draw_session, run_draw  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Draw, write and check the sessions; print the table; 1 if any draw breaks the property."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=40, help="sessions to draw")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first draw (then +1 each)")
    ap.add_argument("--kind", choices=KINDS, help="draw only this generator's sessions")
    ap.add_argument("--only", type=int, nargs="*", help="run just these draw seeds")
    ap.add_argument("--keep", type=Path, help="keep the sessions' files under this folder")
    args = ap.parse_args(argv)
    seeds = args.only or list(range(args.seed, args.seed + args.sessions))
    totals: Counter[str] = Counter()
    codes: Counter[str] = Counter()
    by_kind: Counter[str] = Counter()
    failed: list[tuple[str, list[str]]] = []
    clock = time.perf_counter()
    print(f"{'seed':>8} {'kind':<11} {'perturbed':<28} {'found':>5} {'kept':>4} {'pp s':>6}  "
          "rejected / failures")  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="property-sessions-") as tmp:
        root = args.keep or Path(tmp)
        for seed in seeds:
            draw = draw_session(seed, args.kind)
            out = run_draw(draw, root / f"s{seed}")
            by_kind[draw.kind] += 1
            totals["found"] += out.found
            totals["kept"] += out.kept
            codes.update(out.codes)
            rej = ", ".join(f"{c} {n}" for c, n in sorted(out.codes.items())) or "-"
            mark = f"  FAIL ({len(out.failures)})" if out.failures else ""
            pert = "+".join(n for n, _ in draw.perturbations) or "-"
            row = f"{seed:>8} {draw.kind:<11} {pert:<28} {out.found:>5} {out.kept:>4}"
            print(f"{row} {out.seconds:>6.1f}  {rej}{mark}", flush=True)
            if out.failures:
                failed.append((draw.describe(), out.failures))
    wall = time.perf_counter() - clock
    kinds = ", ".join(f"{k} {n}" for k, n in sorted(by_kind.items()))
    print(f"\n{len(seeds)} sessions ({kinds}) in {wall:.0f} s: {totals['found']} demonstrations, "
          f"{totals['kept']} kept")  # fmt: skip
    for code, n in sorted(codes.items(), key=lambda x: -x[1]):
        print(f"  rejected {code:<22} {n}")
    if not failed:
        print("property holds: no exception, no file lost, no internal_error, no unknown code")
        return 0
    print(f"\n{len(failed)} draws break the property:")
    for what, failures in failed:
        print(f"- {what}")
        for f in failures:
            print("    " + f.replace("\n", "\n    "))
    return 1


if __name__ == "__main__":
    sys.exit(main())
