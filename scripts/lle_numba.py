#!/usr/bin/env python3
"""Independent numba implementation of the project's "paper" Lyapunov estimator.

A benchmark peer (issue 26, item 5) for `worker eval --lle-method paper`: the friction
oscillator of docs/methods.md §1 and the estimator of docs/lyapunov-estimators.md
(`dynamics/src/lyapunov/map.rs`), written again from the documentation and the Rust
source, with the same floating-point operations in the same order, so that at regular
points (λ1 < 0, where rounding differences do not grow) λ1 agrees with the project's to
about 1e-10.

The procedure:
  * state y = (X, Ẋ, z), start at rest y = (0, 0, 0) at t = 0;
  * map G = one classical RK4 step of fixed size h (--map-step); time of step i is
    t = i·h (computed from the step count, not accumulated);
  * every step the 2n + 1 = 7 states x, x ± δ e_j are advanced together, the Jacobian of G
    is the central difference (G(x + δ e_j) − G(x − δ e_j)) / (2δ) along each axis, the
    one-column frame q is multiplied by it and normalised (Gram–Schmidt with k = 1), and
    ln R_11 is accumulated;
  * --t-transient seconds are discarded, then --t-average seconds in --blocks equal blocks
    are averaged; λ1 = (sum of the block sums) / (blocks used · block length). Without
    --fixed-time the averaging stops after ≥ --min-blocks blocks once
    |mean of block estimates| > --confidence · standard error (the worker's default for
    the paper estimator; --fixed-time averages the whole --t-average).

Defaults are those of `LyapunovSettings::paper()`: h = 0.005 s, δ = 1e-4, 200 s transient,
800 s average in 20 blocks, early stop after 5 blocks at 5 standard errors. Parameters
default to docs/methods.md §1 (P0 centre: K1 = 0.75, K2 = 0.3, Ω = 0.6, μk = 0.15; M = 1,
V0 = 0.1, D = 0, μs = 0.3, Vs = 0.1, U0 = 0.1, N0 = 1, σ0 = 100, σ1 = 10, σ2 = 0.1,
z_ba_ratio = 0.7, z_max = g/σ0 unless z_max is set).

Output: one JSON object per point and line on standard output, with "lle",
"uncertainty", "t_averaged", "blocks", "steps" and "seconds" (wall time of the estimate
alone, after the JIT compilation, which a short warm-up run does first and is reported
on standard error). The sticking time is not computed.

Examples:
  scripts/lle_numba.py --at K1=0.75,K2=0.25 --at K1=0.83125,K2=0.1283 --fixed-time
  scripts/lle_numba.py --csv points.csv --set Omega=0.6      # columns named K1, K2, ...
"""

import argparse
import csv
import json
import math
import sys
import time

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover
    sys.exit("lle_numba.py needs numba: pip install numba")

# Parameter vector layout (canonical names of dynamics/src/params.rs).
NAMES = ["M", "V0", "D", "mu_s", "Vs", "U0", "N0", "sigma0", "sigma1", "sigma2", "Omega",
         "K1", "K2", "mu_k", "z_max", "z_ba", "z_ba_ratio"]
ALIASES = {"μs": "mu_s", "mus": "mu_s", "μk": "mu_k", "muk": "mu_k", "σ0": "sigma0",
           "σ1": "sigma1", "σ2": "sigma2", "Ω": "Omega", "omega": "Omega"}
DEFAULTS = {"M": 1.0, "V0": 0.1, "D": 0.0, "mu_s": 0.3, "Vs": 0.1, "U0": 0.1, "N0": 1.0,
            "sigma0": 100.0, "sigma1": 10.0, "sigma2": 0.1, "Omega": 0.6, "K1": 0.75,
            "K2": 0.3, "mu_k": 0.15, "z_ba_ratio": 0.7}
(I_M, I_V0, I_D, I_MUS, I_VS, I_U0, I_N0, I_S0, I_S1, I_S2, I_OM, I_K1, I_K2, I_MUK,
 I_ZMAX, I_ZBA, I_RATIO, I_CONST) = range(18)

PI = math.pi  # = std::f64::consts::PI

# Exit codes of the kernel (the Rust errors of map.rs / lyapunov.rs).
OK, DIVERGED, DEGENERATE = 0, 1, 2


@njit(cache=False, fastmath=False)
def rhs_many(p, inv_m, inv_vs2, t, ys, dys):
    """Oscillator::rhs_many: the forcing once per time, then rhs_forced per copy, with the
    operations of dynamics/src/model.rs in the same order."""
    forcing = p[I_U0] * math.sin(p[I_OM] * t)
    m_k = p[I_MUK]
    for c in range(ys.shape[0] // 3):
        x = ys[3 * c]
        xd = ys[3 * c + 1]
        z = ys[3 * c + 2]
        vr = p[I_V0] - xd
        # z_rate: g = stribeck(vr), a = alpha(z, vr, g)
        g = p[I_N0] * (m_k + (p[I_MUS] - m_k) * math.exp(-vr * vr * inv_vs2))
        if vr * z < 0.0:
            a = 0.0
        else:
            if p[I_CONST] != 0.0:
                z_max = p[I_ZMAX]
                z_ba = p[I_ZBA]
            else:
                z_max = g * (1.0 / p[I_S0])  # model.rs: g · inv_sigma0
                z_ba = p[I_RATIO] * z_max
            az = abs(z)
            if az <= z_ba:
                a = 0.0
            elif az >= z_max:
                a = 1.0
            else:
                a = 0.5 * (math.sin(PI * (az - 0.5 * (z_max + z_ba)) / (z_max - z_ba)) + 1.0)
        zd = vr - a * p[I_S0] / g * z * abs(vr)
        f_r = p[I_S0] * z + p[I_S1] * zd + p[I_S2] * vr
        dys[3 * c] = xd
        dys[3 * c + 1] = (-p[I_D] * xd - p[I_K1] * x * x * x - p[I_K2] * x + p[I_N0] * f_r
                          + forcing) * inv_m
        dys[3 * c + 2] = zd


@njit(cache=False, fastmath=False)
def map_estimate(p, x0, delta, h, transient_steps, block_steps, blocks, min_blocks,
                 confidence, early_stop):
    """map::estimate with k = 1 column (Mode::Largest). Returns (status, block sums, blocks
    used, steps taken, time of failure)."""
    n = 3
    inv_m = 1.0 / p[I_M]
    inv_vs2 = 1.0 / (p[I_VS] * p[I_VS])
    ln = n * (2 * n + 1)
    x = x0.copy()
    q = np.zeros(n)
    q[0] = 1.0
    jg = np.zeros(n * n)
    nxt = np.zeros(n)
    y = np.zeros(ln)
    tmp = np.zeros(ln)
    k1 = np.zeros(ln)
    k2 = np.zeros(ln)
    k3 = np.zeros(ln)
    k4 = np.zeros(ln)
    sums = np.zeros(blocks)
    block_len = float(block_steps) * h
    d = delta
    steps = 0
    used = 0
    total = transient_steps + blocks * block_steps
    acc = 0.0
    while steps < total:
        # ---- AxisMap::step ----
        t = 0.0 + float(steps) * h
        for i in range(n):
            y[i] = x[i]
        for j in range(n):
            base = (1 + 2 * j) * n
            for i in range(n):
                y[base + i] = x[i]
                y[base + n + i] = x[i]
            y[base + j] += d
            y[base + n + j] -= d
        # rk4
        a = 0.5 * h
        rhs_many(p, inv_m, inv_vs2, t, y, k1)
        for i in range(ln):
            tmp[i] = y[i] + a * k1[i]
        rhs_many(p, inv_m, inv_vs2, t + 0.5 * h, tmp, k2)
        for i in range(ln):
            tmp[i] = y[i] + a * k2[i]
        rhs_many(p, inv_m, inv_vs2, t + 0.5 * h, tmp, k3)
        for i in range(ln):
            tmp[i] = y[i] + h * k3[i]
        rhs_many(p, inv_m, inv_vs2, t + h, tmp, k4)
        w = h / 6.0
        for i in range(ln):
            y[i] += w * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        t_next = 0.0 + float(steps + 1) * h
        for i in range(ln):
            if not math.isfinite(y[i]):
                return DIVERGED, sums, used, steps, t_next
        for j in range(n):
            base = (1 + 2 * j) * n
            for i in range(n):
                jg[j * n + i] = (y[base + i] - y[base + n + i]) / (2.0 * d)
        for i in range(n):
            x[i] = y[i]
        for i in range(n):
            nxt[i] = 0.0
        for j in range(n):
            qj = q[j]
            for i in range(n):
                nxt[i] += jg[j * n + i] * qj
        # orthonormalise, one column
        s2 = 0.0
        for i in range(n):
            s2 += nxt[i] * nxt[i]
        norm = math.sqrt(s2)
        if not math.isfinite(norm):
            return DIVERGED, sums, used, steps, t_next
        if not (norm > 0.0):
            return DEGENERATE, sums, used, steps, t_next
        for i in range(n):
            q[i] = nxt[i] / norm
        r_log = math.log(norm)
        steps += 1
        # ---- estimate(): transient, then blocks ----
        if steps > transient_steps:
            acc += r_log
            if (steps - transient_steps) % block_steps == 0:
                sums[used] = acc
                used += 1
                acc = 0.0
                if early_stop and used >= min_blocks:
                    mean, se = mean_and_error(sums, used, block_len)
                    if abs(mean) > confidence * se:
                        break
    return OK, sums, used, steps, 0.0


@njit(cache=False, fastmath=False)
def mean_and_error(sums, nb, block_len):
    """uncertainty.rs mean_and_error for one exponent."""
    s = 0.0
    for b in range(nb):
        s += sums[b] / block_len
    mean = s / float(nb)
    if nb < 2:
        return mean, math.inf
    v = 0.0
    for b in range(nb):
        e = sums[b] / block_len - mean
        v += e * e
    var = v / float(nb - 1)
    return mean, math.sqrt(var / float(nb))


@njit(cache=False, fastmath=False)
def finish(sums, used, block_len):
    """BlockAverages::finish for one exponent: λ1 = Σ sums / (used · block_len)."""
    t_averaged = float(used) * block_len
    s = 0.0
    for b in range(used):
        s += sums[b]
    lle = s / t_averaged
    _, se = mean_and_error(sums, used, block_len)
    return lle, se, t_averaged


def round_half_away(v):
    """Rust's f64::round (halves away from zero), exactly."""
    r = math.trunc(v)
    if abs(v - r) >= 0.5:
        r += math.copysign(1.0, v)
    return r


def steps_of(duration, h, name):
    """map::steps_of: the number of map steps covering `duration` (a whole number)."""
    steps = round_half_away(duration / h)
    if duration > 0.0 and steps < 1.0:
        raise ValueError(f"{name} is shorter than one map step")
    if abs(steps * h - duration) > 1e-9 * max(duration, 1.0):
        raise ValueError(f"{name} must be a whole number of map steps")
    return int(steps)


def canonical(name):
    name = name.strip()
    name = ALIASES.get(name, name)
    if name not in NAMES:
        raise ValueError(f"unknown parameter '{name}' (known: {', '.join(NAMES)})")
    return name


def param_vector(values):
    """Parameters as the kernel's vector; the rules of RawParams::check that matter here."""
    v = dict(DEFAULTS)
    v.update(values)
    for k in ("M", "sigma0", "Vs", "mu_k", "N0", "Omega"):
        if not v[k] > 0.0:
            raise ValueError(f"parameter {k} must be > 0, got {v[k]}")
    if v["mu_s"] < v["mu_k"]:
        raise ValueError("mu_s must be >= mu_k")
    p = np.zeros(18)
    for i, k in enumerate(NAMES[:14]):
        p[i] = float(v[k])
    ratio = float(v["z_ba_ratio"])
    p[I_RATIO] = ratio
    if "z_max" in v:
        p[I_CONST] = 1.0
        p[I_ZMAX] = float(v["z_max"])
        p[I_ZBA] = float(v["z_ba"]) if "z_ba" in v else ratio * float(v["z_max"])
        if not p[I_ZBA] < p[I_ZMAX]:
            raise ValueError("z_ba must be < z_max")
    elif "z_ba" in v:
        raise ValueError("z_ba needs z_max")
    return p, v


def estimate(values, a):
    """One point: dict of parameter values -> result dict (seconds = the kernel's wall time)."""
    p, full = param_vector(values)
    h, delta = a.map_step, a.delta
    transient_steps = steps_of(a.t_transient, h, "t_transient")
    block_steps = steps_of(a.t_average / a.blocks, h, "t_average / blocks")
    x0 = np.zeros(3)  # eval::INITIAL_STATE
    t_start = time.perf_counter()
    status, sums, used, steps, t_fail = map_estimate(
        p, x0, delta, h, transient_steps, block_steps, a.blocks, a.min_blocks,
        a.confidence, not a.fixed_time)
    seconds = time.perf_counter() - t_start
    out = {"params": {k: full[k] for k in NAMES if k in full}}
    block_len = float(block_steps) * h
    if status != OK:
        out.update(status="diverged" if status == DIVERGED else "degenerate", t=t_fail,
                   seconds=seconds)
        return out
    lle, se, t_avg = finish(sums, used, block_len)
    out.update(status="ok", lle=lle, uncertainty=se, chaotic=bool(lle >= 0.0),
               t_averaged=t_avg, blocks=[float(s / block_len) for s in sums[:used]],
               steps=int(steps), rhs_calls=int(steps) * 4 * 7, seconds=seconds)
    if lle > 1.0:  # eval::UNSTABLE_LLE: the worker refuses such a value
        out["status"] = "unstable_map"
    return out


def parse_at(text):
    vals = {}
    for item in text.split(","):
        if not item.strip():
            continue
        if "=" not in item:
            raise ValueError(f"expected NAME=VALUE, got '{item}'")
        k, v = item.split("=", 1)
        vals[canonical(k)] = float(v)
    return vals


def main():
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--at", action="append", default=[], metavar="NAME=V,NAME=V,...",
                    help="a point, e.g. K1=0.8,K2=0.1 (repeat for more points)")
    ap.add_argument("--csv", help="CSV of points: every column named by a parameter "
                    "(K1, K2, Omega, mu_k, ...) is used, others (id, lle, ...) ignored")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="base parameter for every point (overridden by the point's own)")
    ap.add_argument("--map-step", type=float, default=0.005, help="RK4 map step h (s) [0.005]")
    ap.add_argument("--delta", type=float, default=1e-4,
                    help="perturbation of every state component [1e-4]")
    ap.add_argument("--t-transient", type=float, default=200.0, help="transient (s) [200]")
    ap.add_argument("--t-average", type=float, default=800.0,
                    help="(longest) averaging time (s) [800]")
    ap.add_argument("--blocks", type=int, default=20, help="blocks of the averaging time [20]")
    ap.add_argument("--fixed-time", action="store_true",
                    help="always average the whole --t-average (no early stop)")
    ap.add_argument("--min-blocks", type=int, default=5,
                    help="early stop: blocks always averaged [5]")
    ap.add_argument("--confidence", type=float, default=5.0,
                    help="early stop: stop once |LLE| > this many standard errors [5]")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each point this many times and report the fastest [1]")
    a = ap.parse_args()
    if not (0.0 < a.delta < 1.0) or not (0.0 < a.map_step <= 1.0):
        ap.error("--delta must lie in (0, 1) and --map-step in (0, 1]")
    if not 2 <= a.blocks <= 100000 or not 2 <= a.min_blocks <= a.blocks:
        ap.error("--blocks must lie in [2, 100000] and --min-blocks in [2, blocks]")
    try:
        base = {canonical(k): float(v) for k, v in (s.split("=", 1) for s in a.set)}
        points = [dict(base, **parse_at(s)) for s in a.at]
        if a.csv:
            with open(a.csv, newline="") as f:
                for row in csv.DictReader(f):
                    pt = dict(base)
                    for k, v in row.items():
                        k2 = ALIASES.get(k.strip(), k.strip())
                        if k2 in NAMES and v.strip():
                            pt[k2] = float(v)
                    points.append(pt)
        if not points:
            ap.error("no points: give --at or --csv")
        # Check every setting before any work.
        steps_of(a.t_transient, a.map_step, "t_transient")
        steps_of(a.t_average / a.blocks, a.map_step, "t_average / blocks")
        for pt in points:
            param_vector(pt)
    except ValueError as e:
        ap.error(str(e))

    # Warm-up: compile every kernel on a short run of the first point (same types).
    t0 = time.perf_counter()
    warm = argparse.Namespace(**vars(a))
    warm.t_transient, warm.t_average, warm.blocks, warm.min_blocks = (
        10 * a.map_step, 2 * 10 * a.map_step, 2, 2)
    estimate(points[0], warm)
    print(json.dumps({"jit_compile_seconds": time.perf_counter() - t0}), file=sys.stderr)

    for pt in points:
        best = None
        for _ in range(max(1, a.repeat)):
            r = estimate(pt, a)
            if best is None or r["seconds"] < best["seconds"]:
                best = r
        print(json.dumps(best), flush=True)


if __name__ == "__main__":
    main()
