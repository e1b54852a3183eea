#!/usr/bin/env python3
"""Point-by-point comparison of two reference sets of the same plan (issue 26, item 6).

Usage: scripts/compare-reference-sets.py OLD.csv NEW.csv [--k 2]

Both files are compact reference exports (data/reference/*.csv: id, the varying parameters,
status, sticking_time, lle, lle_uncertainty). Rows are matched by id and must have the same
parameter values. Prints one line: the number of points, the largest relative change of the
sticking time, the LLE sign agreement, and how many sign disagreements lie within K
standard errors of zero in both sets (expected: all; a chaotic trajectory amplifies a
last-bit change to a different finite-time estimate, so only points near zero should flip,
unless the point has coexisting attractors and a last-bit change during the transient
picks the other one); then every disagreement outside that, one per line. Exit status 1
if there is any.
"""
import argparse
import csv
import math
import sys


def read(path):
    with open(path, newline="") as f:
        return {r["id"]: r for r in csv.DictReader(f)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--k", type=float, default=2.0, help="standard errors around zero (2)")
    a = ap.parse_args()
    old, new = read(a.old), read(a.new)
    if old.keys() != new.keys():
        print(f"different ids: {len(old)} vs {len(new)} rows", file=sys.stderr)
        return 2
    params = [c for c in next(iter(old.values())) if c not in
              ("id", "status", "sticking_time", "lle", "lle_uncertainty")]
    n = agree = near = 0
    worst_st = 0.0
    st_big = 0
    lle_diffs = []
    outside = []
    for i, o in old.items():
        w = new[i]
        if any(o[p] != w[p] for p in params):
            print(f"id {i}: parameters differ", file=sys.stderr)
            return 2
        if o["status"] != "ok" or w["status"] != "ok":
            continue
        n += 1
        so, sn = float(o["sticking_time"]), float(w["sticking_time"])
        if so != 0.0:
            rel = abs(sn - so) / abs(so)
            worst_st = max(worst_st, rel)
            st_big += rel > 1e-6
        if not o["lle"]:
            continue
        lo, ln_ = float(o["lle"]), float(w["lle"])
        eo, en = float(o["lle_uncertainty"]), float(w["lle_uncertainty"])
        lle_diffs.append(abs(ln_ - lo))
        if (lo >= 0) == (ln_ >= 0):
            agree += 1
        elif abs(lo) <= a.k * eo and abs(ln_) <= a.k * en:
            near += 1
        else:
            outside.append((i, {p: o[p] for p in params}, lo, eo, ln_, en))
    m = len(lle_diffs)
    line = (f"{n} points; sticking time max relative change {worst_st:.2e}, "
            f"{st_big} points changed by more than 1e-6")
    if m:
        lle_diffs.sort()
        line += (f"; LLE |change| median {lle_diffs[m // 2]:.2e}, max {lle_diffs[-1]:.2e}; "
                 f"sign agrees on {agree}/{m} ({100 * agree / m:.2f} %), "
                 f"{near} disagreements within {a.k:g} s.e. of zero, {len(outside)} outside")
    print(line)
    for i, p, lo, eo, ln_, en in outside:
        print(f"  id {i} {p}: old {lo:+.5f} ± {eo:.5f}, new {ln_:+.5f} ± {en:.5f}")
    return 1 if outside else 0


if __name__ == "__main__":
    sys.exit(main())
