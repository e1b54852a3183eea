"""Branin's function, shared by both examples (imported from the model's directory)."""
import math


def branin(x1, x2):
    b = 5.1 / (4.0 * math.pi * math.pi)
    c = 5.0 / math.pi
    t = 1.0 / (8.0 * math.pi)
    d = x2 - b * x1 * x1 + c * x1 - 6.0
    return d * d + 10.0 * (1.0 - t) * math.cos(x1) + 10.0
