#!/usr/bin/env python3
"""Branin's function as a persistent model (README, "Your own simulator").

One JSON request per line on stdin, one JSON response per line on stdout (flushed):
    {"id": 7, "params": {"x1": 0.5, "x2": 3.0}}  ->  {"id": 7, "outputs": {"f": 1.25}}
Anything written to stderr goes to the worker's log. The function's minimum is 0.397887,
at (-pi, 12.275), (pi, 2.275) and (9.42478, 2.475).
"""
import json
import sys

from branin_function import branin  # the model's directory is on the import path

for line in sys.stdin:
    request = json.loads(line)
    p = request["params"]
    response = {"id": request["id"], "outputs": {"f": branin(p["x1"], p["x2"])}}
    print(json.dumps(response), flush=True)
