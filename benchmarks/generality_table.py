"""The generality grid of issue 12: every listed arm, three planes, three contact laws,
two sensorless estimators, all at defaults (10 s runs, window [5, 10] s).

The cases come from each arm's own kinematics (``tests/generality.py``). Prints
one line per run, writes ``generality.json`` and ``generality.md`` (the table the
README shows) to ``--out``, and with ``--readme`` replaces the table between the
``<!-- generality:begin -->`` / ``<!-- generality:end -->`` markers of README.md.

    python benchmarks/generality_table.py [--arms ur5,panda] [--representative]
                                          [--workers 1] [--readme] [--merge FILE ...]

``--merge`` takes the rows of earlier runs (a ``generality.json``, or the lines
this script prints) as done: those cells are not run again and the table shows
them, so one arm can be re-run (``--arms``) or a long grid resumed. ``ur3``
loads the UR5's model (example-robot-data 5.0 reads ``ur5_robot.urdf`` for it):
its cells are not run twice, the ``ur5`` rows show them (``--no-alias`` runs both).

The whole grid is 162 runs (about 15 s each on one idle core).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import generality as G  # noqa: E402

#: Arms whose model is another listed arm's: their cells are that arm's.
ALIASES = {"ur3": "ur5"}


def _read_rows(path) -> list:
    text = Path(path).read_text()
    if text.lstrip().startswith("["):
        return json.loads(text)
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def _one(cell):
    arm, plane, contact, est = cell
    from ttcaf_pin.robot import load_robot

    t0 = time.perf_counter()
    try:
        robot = load_robot(arm)
    except Exception as exc:  # an arm of the list that does not load
        return {"cell": cell, "skipped": f"does not load: {str(exc).splitlines()[0][:120]}"}
    try:
        m = G.run_case(G.case(arm, plane, contact, est, robot=robot))
    except Exception as exc:
        return {"cell": cell, "error": f"{type(exc).__name__}: {str(exc)[:200]}"}
    return {
        "cell": cell,
        "peak": m["force_error_peak_pct"],
        "diverged": m.get("diverged"),
        "warnings": m.get("warnings", []),
        "wall_s": time.perf_counter() - t0,
    }


def table(rows, expected=()) -> str:
    """Markdown: one row per (arm, plane), one column per (contact, estimator);
    the cells of ``expected`` without a row are listed as not run."""
    cols = [(c, e) for c in G.CONTACTS for e in G.ESTIMATORS]
    short = {"spring": "spring", "kelvin-voigt": "KV", "hunt-crossley": "HC"}
    by = {tuple(r["cell"]): r for r in rows}
    head = "| arm | plane | " + " | ".join(f"{short[c]} {e}" for c, e in cols) + " |"
    out = [head, "|" + "---|" * (2 + len(cols))]
    arms = list(dict.fromkeys([c[0] for c in expected] + [r["cell"][0] for r in rows]))
    for arm in arms:
        for plane in G.PLANES:
            cells = []
            for c, e in cols:
                r = by.get((arm, plane, c, e))
                if r is None:
                    cells.append("")
                elif "skipped" in r:
                    cells.append("skipped")
                elif "error" in r:
                    cells.append("error")
                elif r["diverged"] is not None:
                    cells.append(f"diverged {r['diverged']:.2f} s")
                else:
                    cells.append(f"{r['peak']:.2f} %")
            out.append(f"| {arm} | {plane} | " + " | ".join(cells) + " |")
    out.append("")
    have = {tuple(r["cell"]) for r in rows}
    missing: dict = {}
    for c in expected:
        if tuple(c) not in have:
            missing[c[0]] = missing.get(c[0], 0) + 1
    own = [r for r in rows if "alias_of" not in r]  # an alias's cells are counted once
    for e in G.ESTIMATORS:
        vals = [
            r["peak"]
            for r in own
            if r["cell"][3] == e and "peak" in r and "error" not in r and not r.get("diverged")
        ]
        bad = [r for r in own if r["cell"][3] == e and r.get("diverged") is not None]
        if vals:
            out.append(
                f"- {e}: {len(vals)} runs, median peak force error "
                f"{statistics.median(vals):.2f} %, worst {max(vals):.2f} %, "
                f"{len(bad)} diverged"
            )
    skipped = sorted({r["cell"][0] + ": " + r["skipped"] for r in rows if "skipped" in r})
    for s in skipped:
        out.append(f"- skipped {s}")
    for arm, k in missing.items():
        out.append(f"- not run: {arm}, {k} cells (blank)")
    errors = [r for r in own if "error" in r]
    for r in errors:
        out.append(f"- error {'/'.join(r['cell'])}: {r['error']}")
    for a in sorted({r["cell"][0] for r in rows if "alias_of" in r}):
        b = next(r["alias_of"] for r in rows if r["cell"][0] == a and "alias_of" in r)
        out.append(f"- {a}: the same model as {b} (example-robot-data loads it for {a}): "
                   f"its rows are {b}'s runs, counted once")  # fmt: skip
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--arms", default=",".join(G.ARMS))
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", default="ttcaf-out/generality")
    p.add_argument("--readme", action="store_true", help="update README.md's table")
    p.add_argument(
        "--representative",
        action="store_true",
        help="only the default suite's cells (two per arm) instead of the whole grid",
    )
    p.add_argument("--merge", nargs="*", default=[], help="rows of earlier runs to reuse")
    p.add_argument("--no-alias", action="store_true", help="run ur3 too (the UR5's model)")
    p.add_argument("--no-run", action="store_true", help="only tabulate the merged rows")
    args = p.parse_args(argv)
    arms = args.arms.split(",")
    cells = list(G.representative(arms) if args.representative else G.grid(arms))
    done = {}
    for f in args.merge:
        for r in _read_rows(f):
            done[tuple(r["cell"])] = {**r, "cell": list(r["cell"])}
    alias = {} if args.no_alias else {a: b for a, b in ALIASES.items() if b in arms}
    todo = [] if args.no_run else [c for c in cells if c not in done and c[0] not in alias]
    rows = [done[c] for c in cells if c in done and c[0] not in alias]
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for r in ex.map(_one, todo):
            rows.append(r)
            peak = r.get("peak", math.nan)
            print(json.dumps({**r, "peak": peak}), flush=True)
    by = {tuple(r["cell"]): r for r in rows}
    rows = [by[c] for c in cells if c in by]
    for a, b in alias.items():  # shown, not counted twice
        for c in cells:
            if c[0] == a and (b, *c[1:]) in by:
                rows.append({**by[(b, *c[1:])], "cell": [a, *c[1:]], "alias_of": b})
    rows.sort(key=lambda r: cells.index(tuple(r["cell"])))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "generality.json").write_text(json.dumps(rows, indent=1) + "\n")
    md = table(rows, expected=cells)
    (out / "generality.md").write_text(md)
    print(md)
    if args.readme:
        readme = ROOT / "README.md"
        text = readme.read_text()
        a, b = "<!-- generality:begin -->", "<!-- generality:end -->"
        if a in text and b in text:
            pre, rest = text.split(a, 1)
            _, post = rest.split(b, 1)
            readme.write_text(pre + a + "\n" + md + b + post)
    return 0


if __name__ == "__main__":
    sys.exit(main())
