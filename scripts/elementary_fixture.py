#!/usr/bin/env python3
"""High-precision values of exp, sin and ln for dynamics/tests/elementary.rs (issue 26).

Writes dynamics/tests/fixtures/elementary.csv: one row per argument, `function,group,x,hi,lo`
with x, hi and lo as the hexadecimal bits of doubles; hi + lo is the function's value at x
computed by mpmath with 200 bits (hi the nearest double, lo the nearest double of the
rest), so that a test measures the error of a double result in ulps to about 2^-50 ulp;
for exp's subnormal results, hi + lo is the value in units of the smallest subnormal.

The arguments cover the model's ranges (docs/methods.md §1): the Stribeck exponent
−V_R²/V_s² (V_R up to ±0.7 m/s: [−50, 0]), the friction switch's sine on [−π/2, π/2], the
forcing Ω t (Ω ≤ 2, t ≤ 1000: [0, 2000]), the Lyapunov sums' logarithms of growth factors
([1e-30, 1e30] and near 1); and the functions' whole stated domains: exp over its normal
and subnormal results, sin near multiples of π/2 (the hard cases of the reduction) and up
to 2^20·π/2, ln of subnormals. Seeded: the file is the same on every run.

Usage: scripts/elementary_fixture.py  (needs mpmath: pip install mpmath)
"""
import math
import random
import struct
from pathlib import Path

import mpmath

mpmath.mp.prec = 200


def bits(x: float) -> str:
    return f"{struct.unpack('<Q', struct.pack('<d', x))[0]:016x}"


def split(v) -> tuple[float, float]:
    hi = float(v)
    return hi, float(v - mpmath.mpf(hi))


def main() -> None:
    rng = random.Random(26)
    n = 300
    groups = {
        ("exp", "stribeck"): [rng.uniform(-50.0, 0.0) for _ in range(n)],
        ("exp", "normal"): [rng.uniform(-708.0, 709.7) for _ in range(n)],
        ("exp", "subnormal"): [rng.uniform(-745.0, -708.5) for _ in range(100)],
        ("sin", "switch"): [rng.uniform(-math.pi / 2, math.pi / 2) for _ in range(n)],
        ("sin", "forcing"): [rng.uniform(0.0, 2000.0) for _ in range(n)],
        ("sin", "wide"): [rng.uniform(-1.647e6, 1.647e6) for _ in range(n)],
        ("sin", "near-multiples"): [float(mpmath.mpf(k) * mpmath.pi / 2)
                                    for k in sorted(rng.sample(range(1, 1 << 20), n))],
        ("ln", "wide"): [math.exp(rng.uniform(-69.0, 69.0)) for _ in range(n)],
        ("ln", "near-one"): [rng.uniform(0.7, 1.45) for _ in range(n)],
        ("ln", "subnormal"): [rng.uniform(1.0, 2.0 ** 52) * 2.0 ** -1074 for _ in range(100)],
    }
    fns = {"exp": mpmath.exp, "sin": mpmath.sin, "ln": mpmath.log}
    rows = ["function,group,x,hi,lo"]
    for (f, g), xs in groups.items():
        for x in xs:
            v = fns[f](mpmath.mpf(x))
            # A subnormal result of exp is given in units of the smallest subnormal
            # (v · 2^1074), whose fraction a double pair could not carry otherwise.
            hi, lo = split(v * mpmath.mpf(2) ** 1074 if g == "subnormal" and f == "exp" else v)
            rows.append(f"{f},{g},{bits(x)},{bits(hi)},{bits(lo)}")
    out = Path(__file__).resolve().parent.parent / "dynamics/tests/fixtures/elementary.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(rows) + "\n")
    print(f"{out}: {len(rows) - 1} values")


if __name__ == "__main__":
    main()
