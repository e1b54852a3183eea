#!/usr/bin/env python3
"""Branin's function as a one-shot model that only reads and writes files, as many legacy
codes do: the worker starts it once per evaluation in a scratch directory holding
`params.json` ({"id": ..., "params": {...}}); it writes `results.json` ({"outputs": {...}})
and exits 0. A non-zero exit is a failed evaluation (its scratch directory is kept).
"""
import json

from branin_function import branin

with open("params.json") as f:
    p = json.load(f)["params"]
with open("results.json", "w") as f:
    json.dump({"outputs": {"f": branin(p["x1"], p["x2"])}}, f)
