#!/usr/bin/env python3
"""Branin's function as a persistent model (README, "Your own simulator").

One JSON request per line on stdin, one JSON response per line on stdout (flushed):
    {"id": 7, "params": {"x1": 0.5, "x2": 3.0}}  ->  {"id": 7, "outputs": {"f": 1.25}}
Anything written to stderr goes to the worker's log. The function's minimum is 0.397887,
at (-pi, 12.275), (pi, 2.275) and (9.42478, 2.475).
"""
import json
import math
import sys


def branin(x1, x2):
    b = 5.1 / (4.0 * math.pi * math.pi)
    c = 5.0 / math.pi
    t = 1.0 / (8.0 * math.pi)
    d = x2 - b * x1 * x1 + c * x1 - 6.0
    return d * d + 10.0 * (1.0 - t) * math.cos(x1) + 10.0


for line in sys.stdin:
    request = json.loads(line)
    p = request["params"]
    response = {"id": request["id"], "outputs": {"f": branin(p["x1"], p["x2"])}}
    print(json.dumps(response), flush=True)
