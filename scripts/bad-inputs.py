#!/usr/bin/env python3
"""Bad-input sweep of the `coordinator` and `worker` command lines (issue 23).

Every case runs one command line against the release binaries in a temporary directory of
its own (the process's working directory), in its own process group (setsid), with a 30 s
timeout after which the whole group is killed. A case expects one of:

  refuse  exit non-zero, no panic, within SLOW_S seconds, a non-empty stderr that names the
          cause (one of `cause`, case-insensitive regexes, matches; none of `forbid` does),
          none of `no_files` left behind and every file of `unchanged` byte-identical;
  accept  a control that must succeed (exit 0, no panic, no hang);
  either  an input a careful tool may handle or refuse (e.g. a non-UTF-8 path): no panic,
          no hang, and if it is refused, the refusal obeys the `refuse` rules above.

A failing case is reported with its kinds: panic (exit 101, "panicked", or killed by a
signal such as an allocation abort), hang (timeout), accepted (exit 0 where a refusal was
expected), refused-control, silent (empty stderr), cause-missing (the message names none of
the causes, or is misleading), files-left, files-changed, slow (a refusal after SLOW_S).
Causes are looked for in the message itself, not in clap's usage line or tips.

Commands that take them get `--root <tmp>/iox --study <unique id>` (iceoryx2 isolation),
and `--workers 1` / `--quiet` / tiny grids so that a case wrongly accepted does little work.
Grid, shard and journal fixtures are made once, by the binaries themselves, at the start.

Usage: scripts/bad-inputs.py [--bin-dir DIR] [-k SUBSTRING] [--jobs N] [--list]
                             [--keep] [--report FILE]
Prints one line per failing case, then `N passed, M failed`; exit code 0 only if all pass.
Python 3.11, standard library only.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import hashlib
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

TIMEOUT_S = 30.0  # a case still running after this is a hang; its process group is killed
SLOW_S = 10.0  # a refusal that takes longer than this did work before refusing
U64_MAX = "18446744073709551615"
U64_OVER = "18446744073709551616"
U32_OVER = "4294967296"

REPO = Path(__file__).resolve().parent.parent

# ---------------------------------------------------------------------------------------
# Cases
# ---------------------------------------------------------------------------------------

Arg = str | bytes
Setup = Callable[[Path], None]


@dataclasses.dataclass
class Case:
    id: str
    argv: list[Arg]  # 'coordinator' or 'worker', then the arguments
    expect: str = "refuse"  # 'refuse' | 'accept' | 'either'
    cause: tuple[str, ...] = ()  # regexes; one must match stderr on a refusal
    forbid: tuple[str, ...] = ()  # regexes; none may match stderr on a refusal
    no_files: tuple[Arg, ...] = ()  # paths (relative to the case dir) absent after a refusal
    unchanged: tuple[str, ...] = ()  # files that a refusal must leave byte-identical
    iox: bool = False  # append --root <tmp>/iox --study <id>
    fixtures: tuple[str, ...] = ()  # fixtures copied into the case dir before `setup`
    setup: Setup | None = None  # writes the case's input files
    # Processes started before the command (same placeholders), each with a settle time.
    background: tuple[tuple[list[Arg], float], ...] = ()
    wait_for: str | None = None  # a file the background must create before the command
    late_setup: Setup | None = None  # run once the background is ready (e.g. links to its output)


CASES: list[Case] = []

# Options of the shared base command lines that a case may override: an earlier occurrence
# is dropped, so that the case tests its own value and not clap's "used multiple times".
OVERRIDABLE = {"--workers", "--threads", "--cache", "-o", "--reference", "--problem", "--sizes", "--points"}


def overridden(argv: list[Arg]) -> list[Arg]:
    out: list[Arg] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in OVERRIDABLE and a in argv[i + 2:]:
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def add(id: str, argv: list[Arg], **kw) -> None:
    """Registers a case; ids are unique."""
    if any(c.id == id for c in CASES):
        raise SystemExit(f"duplicate case id {id}")
    argv = overridden(list(argv))
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in kw.items()}
    for k in ("cause", "forbid", "no_files", "unchanged", "fixtures"):
        if isinstance(kw.get(k), (str, bytes)):
            kw[k] = (kw[k],)
    CASES.append(Case(id, list(argv), **kw))


# --- set-up helpers ---------------------------------------------------------------------


def files(**contents: str | bytes) -> Setup:
    """Writes files (name=content; `__` in a name stands for `/`, `_dot_` for `.`)."""

    def setup(d: Path) -> None:
        for name, text in contents.items():
            p = d / name.replace("__", "/").replace("_dot_", ".")
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(text if isinstance(text, bytes) else text.encode())

    return setup


def write(name: Arg, content: str | bytes) -> Setup:
    """Writes one file whose name may be bytes (non-UTF-8)."""

    def setup(d: Path) -> None:
        p = os.path.join(os.fsencode(d), os.fsencode(name))
        with open(p, "wb") as f:
            f.write(content if isinstance(content, bytes) else content.encode())

    return setup


def mkdir(*names: str) -> Setup:
    def setup(d: Path) -> None:
        for n in names:
            (d / n).mkdir(parents=True, exist_ok=True)

    return setup


def chain(*steps: Setup) -> Setup:
    def setup(d: Path) -> None:
        for s in steps:
            s(d)

    return setup


def edit(name: str, fn: Callable[[list[str]], list[str]]) -> Setup:
    """Rewrites a text file line by line (fn gets and returns the list of lines)."""

    def setup(d: Path) -> None:
        p = d / name
        lines = p.read_text().split("\n")
        p.write_text("\n".join(fn(lines)))

    return setup


def replace(name: str, old: str, new: str, count: int = 1) -> Setup:
    def setup(d: Path) -> None:
        p = d / name
        text = p.read_text()
        if old not in text:
            raise RuntimeError(f"set-up: {old!r} not in {name}")
        p.write_text(text.replace(old, new, count))

    return setup


def remove(*names: str) -> Setup:
    def setup(d: Path) -> None:
        for n in names:
            p = d / n
            shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()

    return setup


def rename_bytes(old: str, new: bytes) -> Setup:
    def setup(d: Path) -> None:
        os.rename(os.path.join(os.fsencode(d), os.fsencode(old)), os.path.join(os.fsencode(d), new))

    return setup


def symlink(target: str, link: str) -> Setup:
    return lambda d: os.symlink(target, d / link)


GARBAGE = bytes(range(256)) * 4 + b"\x00\xff\xfe\n\x89PNG\r\n"

# --- the problems and grids the cases start from ------------------------------------------

# A cheap sticking-time problem: 4 one-shot TPLHD points, ~1 s as a study.
GOOD_TOML = """qoi = "sticking_time"
[vary]
K1 = [0.5, 1.0]
K2 = [0.0, 0.6]
[fixed]
Omega = 0.6
[study]
sampler = "tplhd"
budget = 4
initial = 4
"""

# A cheap LLE problem: 2 one-shot points of the perturbation estimator.
LLE_TOML = """qoi = "lle"
[vary]
K2 = [0.0, 0.5]
[fixed]
Omega = 0.6
K1 = 1.0
[study]
sampler = "tplhd"
budget = 2
initial = 2
"""

BOX = ["--vary", "K1=0.5:1.0", "--vary", "K2=0:0.6", "--n", "4", "--no-lle", "--set", "Omega=0.6"]
GRID = ["coordinator", "grid", "--workers", "1", "--quiet"]
GRID_OUT = ("out.csv", "out.csv.settings.json", "out.csv.lock")
RUN = ["coordinator", "run", "--reference", "none", "--workers", "1", "--quiet", "--cache", "cache"]
STUDY_OUT = ("study",)

# Fixtures: (name, files it leaves, command).
FIXTURES: dict[str, tuple[list[str], list[Arg]]] = {
    "grid": (["grid.csv", "grid.csv.settings.json"], [*GRID, *BOX, "-o", "grid.csv"]),
    "grid-o9": (
        ["grid-o9.csv", "grid-o9.csv.settings.json"],
        [*GRID, *BOX[:-1], "Omega=0.9", "-o", "grid-o9.csv"],
    ),
    "grid-box": (
        ["grid-box.csv", "grid-box.csv.settings.json"],
        [*GRID, "--vary", "K1=0.6:0.9", "--vary", "K2=0.1:0.3", *BOX[4:], "-o", "grid-box.csv"],
    ),
    "part-1": (["part-1.csv", "part-1.csv.settings.json"], [*GRID, *BOX, "--shard", "1/2", "-o", "part-1.csv"]),
    "part-2": (["part-2.csv", "part-2.csv.settings.json"], [*GRID, *BOX, "--shard", "2/2", "-o", "part-2.csv"]),
    "other-2": (
        ["other-2.csv", "other-2.csv.settings.json"],
        [*GRID, *BOX[:5], "6", *BOX[6:], "--shard", "2/2", "-o", "other-2.csv"],
    ),
    "study": (["study"], [*RUN, "--problem", "good.toml", "-o", "study"]),
}


def flag_cause(flag: str) -> tuple[str, ...]:
    """Loose causes for a flag: its name with `-` or `_` (`--t-average` → `t.average`)."""
    stem = flag.lstrip("-")
    return (re.escape(flag), stem.replace("-", "."))


# ---------------------------------------------------------------------------------------
# worker eval / trace / scan / serve
# ---------------------------------------------------------------------------------------


def worker_cases() -> None:
    # Numeric settings of an evaluation: each bad value alone, the rest defaults (a point
    # wrongly accepted costs ~50 ms, unless the value makes it run for ever).
    numeric = {
        "--rtol": ["-1", "0", "NaN", "inf", "1e300", "", "abc"],
        "--atol": ["-1", "NaN", "inf", "1e300", ""],
        "--h-max": ["-1", "0", "NaN", ""],
        "--window-start": ["-1", "NaN", "inf", "1e300"],
        "--window-end": ["-1", "0", "NaN", "inf", "1e300"],
        "--threshold": ["-1", "0", "NaN", "inf"],
        "--t-transient": ["-1", "NaN", "inf", "1e300"],
        "--t-average": ["-1", "0", "NaN", "inf", "1e300"],
        "--blocks": ["0", "-1", U64_MAX, U64_OVER, "1.5", ""],
        "--max-growth": ["-1", "0", "NaN", "inf"],
        "--min-blocks": ["-1", U64_MAX],
        "--confidence": ["-1", "NaN"],
        "--delta": ["-1", "0", "NaN", "inf", "1e300"],
    }
    extra_cause = {
        "--window-start": ("window", "t_start"),
        "--window-end": ("window", "t_end"),
        "--min-blocks": ("blocks",),
        "--delta": ("δ",),
    }
    for flag, values in numeric.items():
        for v in values:
            add(f"eval{flag}={v or 'empty'}", ["worker", "eval", flag, v],
                cause=flag_cause(flag) + extra_cause.get(flag, ()))
    for v in ["-1", "0", "NaN", "inf", "1e300"]:
        add(f"eval--map-step={v}", ["worker", "eval", "--lle-method", "paper", "--map-step", v],
            cause=flag_cause("--map-step"))
    for v in ["bogus", "", "tangent", "PAPER"]:
        add(f"eval--lle-method={v or 'empty'}", ["worker", "eval", "--lle-method", v],
            cause=("lle.method", "tangent"))
    add("eval--control=bogus", ["worker", "eval", "--control", "bogus"], cause="control")
    add("eval--no-lle+--delta", ["worker", "eval", "--no-lle", "--delta", "1e-6"], cause=("no.lle", "delta"))
    add("eval--fixed-time+--confidence", ["worker", "eval", "--fixed-time", "--confidence", "3"],
        cause=("fixed.time", "confidence"))
    add("eval-unknown-flag", ["worker", "eval", "--bogus"], cause="bogus")
    add("eval-positional", ["worker", "eval", "K1=0.8"], cause=("K1=0.8", "unexpected"))
    add("eval-control", ["worker", "eval", "--no-lle", "--set", "K1=0.8"], expect="accept")
    add("eval-control-alias", ["worker", "eval", "--no-lle", "--set", "Ω=0.7"], expect="accept")

    # Model parameters through --set (sticking time only: cheap when wrongly accepted).
    names = ["M", "V0", "D", "mu_s", "Vs", "U0", "N0", "sigma0", "sigma1", "sigma2",
             "Omega", "K1", "K2", "mu_k"]
    alias = {"mu_s": "μs", "mu_k": "μk", "sigma0": "σ0", "sigma1": "σ1", "sigma2": "σ2", "Omega": "Ω"}

    def pcause(n: str) -> tuple[str, ...]:
        # The exact name as a word (a case-insensitive `M` would match any message).
        return tuple(rf"(?-i:(?<!\w){re.escape(x)}(?!\w))" for x in (n, *([alias[n]] if n in alias else [])))

    for n in names:
        for v in ["NaN", "inf", "-inf"]:
            add(f"eval--set-{n}={v}", ["worker", "eval", "--no-lle", "--set", f"{n}={v}"], cause=pcause(n))
    # Negative where the model needs a positive (or non-negative) value; zero where it divides.
    for n in ["M", "N0", "sigma0", "sigma1", "Vs", "Omega", "D", "K1", "mu_s", "mu_k"]:
        add(f"eval--set-{n}=-1", ["worker", "eval", "--no-lle", "--set", f"{n}=-1"], cause=pcause(n))
    for n in ["M", "Vs", "sigma0", "Omega"]:
        add(f"eval--set-{n}=0", ["worker", "eval", "--no-lle", "--set", f"{n}=0"], cause=pcause(n))
    # Overflow-sized values: refused before 50 M integration steps, not after.
    for n, v in [("K2", "1e29"), ("K2", "1e300"), ("K1", "1e300"), ("Omega", "1e300"), ("sigma0", "1e300"),
                 ("M", "1e-300")]:
        add(f"eval--set-{n}={v}", ["worker", "eval", "--no-lle", "--set", f"{n}={v}"], cause=pcause(n))
    add("eval--set-K1=0,K2<0", ["worker", "eval", "--no-lle", "--set", "K1=0", "--set", "K2=-0.1"],
        cause=("K1", "K2", "restoring", "stiffness"))
    for tag, s in [("unknown-name", "Foo=1"), ("no-equals", "K1"), ("no-name", "=1"), ("no-value", "K1="),
                   ("text-value", "K1=abc"), ("double-equals", "K1==1"), ("two-values", "K1=0.5=0.6"),
                   ("fullwidth-digits", "K1=０.８"), ("comma-list", "Omega=0.6,K1=0.8"), ("empty", ""),
                   ("hex", "K1=0x1"), ("unicode-name", "Ωmega=0.6")]:
        cause = {"unknown-name": ("Foo",), "empty": ("set", "name", "empty")}.get(tag, ("K1", "Omega", "set"))
        if tag == "unicode-name":
            cause = ("Ωmega",)
        add(f"eval--set-{tag}", ["worker", "eval", "--no-lle", "--set", s], cause=cause)
    add("eval--set-non-utf8-value", ["worker", "eval", "--no-lle", "--set", b"K1=\xff"], cause=("K1", "UTF", "set"))
    add("eval--set-non-utf8-name", ["worker", "eval", "--no-lle", "--set", b"\xff=1"], cause=("UTF", "set", "name"))
    # One value per parameter: a second --set of the same parameter is a conflict, not "last wins".
    for tag, a, b in [("Omega-twice", "Omega=0.6", "Omega=0.9"), ("Omega-alias", "Omega=0.6", "Ω=0.9"),
                      ("Omega-same-twice", "Omega=0.6", "Omega=0.6"), ("mu_k-alias", "mu_k=0.1", "μk=0.12"),
                      ("sigma0-alias", "σ0=100", "sigma0=120")]:
        add(f"eval--set-{tag}", ["worker", "eval", "--no-lle", "--set", a, "--set", b],
            cause=("Omega", "Ω", "mu_k", "μk", "sigma0", "σ0", "twice", "once"))
    for n, v in [("z_max", "-1"), ("z_max", "NaN"), ("z_ba", "-1"), ("z_ba_ratio", "-0.5"), ("z_ba_ratio", "NaN")]:
        add(f"eval--set-{n}={v}", ["worker", "eval", "--no-lle", "--set", f"{n}={v}"], cause=re.escape(n))

    # worker trace
    tr = ["worker", "trace", "-o", "t.csv"]
    t_out = ("t.csv", "s.csv")
    for flag, vals, cause in [
        ("--dt", ["0", "-1", "NaN", "inf", "1e-300"], ("dt", "samples", "points")),
        ("--t-end", ["-1", "NaN", "inf", "1e300"], ("t.end",)),
        ("--from", ["NaN", "300", "-inf"], ("from", "t.end")),
    ]:
        for v in vals:
            add(f"trace{flag}={v}", [*tr, flag, v], cause=cause, no_files=t_out)
    add("trace--rtol=NaN", [*tr, "--rtol", "NaN"], cause="rtol", no_files=t_out)
    add("trace--strobe-Omega=0", [*tr, "--strobe", "s.csv", "--set", "Omega=0"], cause=("Omega", "Ω", "forcing"),
        no_files=t_out)
    for v in ["NaN", "1e300", "-1"]:
        add(f"trace--strobe-from={v}", [*tr, "--strobe", "s.csv", "--strobe-from", v],
            cause=("strobe",), no_files=t_out)
    add("trace--strobe-same-as-out", [*tr, "--strobe", "t.csv", "--t-end", "200"], cause=("strobe", "t.csv", "same"),
        no_files=t_out)
    add("trace-out-empty", ["worker", "trace", "-o", "", "--t-end", "10"], cause=("out", "path", "file"))
    add("trace-out-dir", ["worker", "trace", "-o", "adir", "--t-end", "10"], cause="adir", setup=mkdir("adir"))
    add("trace-out-missing-dir", ["worker", "trace", "-o", "nodir/t.csv", "--t-end", "10"], cause="nodir",
        no_files=("nodir",))
    add("trace-out-under-file", ["worker", "trace", "-o", "afile/t.csv", "--t-end", "10"], cause="afile",
        setup=files(afile="x"), unchanged=("afile",))
    add("trace-out-non-utf8", ["worker", "trace", "-o", b"t\xff.csv", "--t-end", "10"], expect="either",
        cause=("t.*csv",))
    add("trace-control", [*tr, "--t-end", "10"], expect="accept")

    # worker scan (3 points, sticking time only)
    sc = ["worker", "scan", "--points", "3", "--no-lle", "-o", "s.csv"]
    s_out = ("s.csv", "b.csv")
    for tag, args, cause in [
        ("param=Foo", ["--param", "Foo"], ("Foo",)),
        ("param=empty", ["--param", ""], ("param", "name")),
        ("points=0", ["--points", "0"], ("points",)),
        ("points=1", ["--points", "1"], ("points",)),
        ("points=u64max", ["--points", U64_MAX], ("points",)),
        ("from=NaN", ["--from", "NaN"], ("--from",)),
        ("to=inf", ["--to", "inf"], ("--to",)),
        ("Omega-negative", ["--param", "Omega", "--from", "-1", "--to", "1"], ("Omega", "Ω")),
        ("threads=0", ["--threads", "0"], ("threads",)),
        ("bifurcation-strobe-NaN", ["--bifurcation", "b.csv", "--strobe-from", "NaN"], ("strobe",)),
        ("bifurcation-same-as-out", ["--bifurcation", "s.csv"], ("bifurcation", "s.csv", "same")),
        ("set-and-swept", ["--param", "Omega", "--set", "Omega=0.5"], ("Omega", "Ω")),
        ("set-twice", ["--param", "K1", "--set", "Omega=0.6", "--set", "Ω=0.7"], ("Omega", "Ω")),
        ("K2=1e29", ["--param", "K1", "--set", "K2=1e29"], ("K2",)),
    ]:
        add(f"scan-{tag}", [*sc, *args], cause=cause, no_files=s_out)
    add("scan-out-dir", ["worker", "scan", "--points", "3", "--no-lle", "-o", "adir"], cause="adir",
        setup=mkdir("adir"))
    add("scan-out-non-utf8", ["worker", "scan", "--points", "3", "--no-lle", "-o", b"s\xff.csv"], expect="either")
    add("scan-control-alias", [*sc, "--param", "Ω", "--from", "0.5", "--to", "0.7"], expect="accept")

    # worker serve (without a coordinator it gives up after --connect-timeout 1: a bad
    # value wrongly accepted shows as "no coordinator appeared", which names no cause)
    sv = ["worker", "serve", "--connect-timeout", "1"]
    for tag, args, cause in [
        ("study=empty", ["--study", "", "--index", "0"], ("study",)),
        ("study=slash", ["--study", "a/b", "--index", "0"], ("study",)),
        ("study=dotdot", ["--study", "..", "--index", "0"], ("study",)),
        ("study=33-chars", ["--study", "x" * 33, "--index", "0"], ("study",)),
        ("study=unicode", ["--study", "stüdy", "--index", "0"], ("study",)),
        ("study=non-utf8", ["--study", b"s\xff", "--index", "0"], ("study", "UTF")),
        ("index=64", ["--study", "bi-serve", "--index", "64"], ("index",)),
        ("index=u32-over", ["--study", "bi-serve", "--index", U32_OVER], ("index",)),
        ("index=-1", ["--study", "bi-serve", "--index", "-1"], ("index",)),
        ("index-missing", ["--study", "bi-serve"], ("index",)),
        ("index-twice", ["--study", "bi-serve", "--index", "0", "--index", "1"], ("index",)),
        ("heartbeat=0", ["--study", "bi-serve", "--index", "0", "--heartbeat-ms", "0"], ("heartbeat",)),
        ("heartbeat=u64max", ["--study", "bi-serve", "--index", "0", "--heartbeat-ms", U64_MAX], ("heartbeat",)),
        ("connect-no-token", ["--study", "bi-serve", "--connect", "tcp/127.0.0.1:1"], ("token",)),
        ("connect-no-zenoh", ["--study", "bi-serve", "--connect", "tcp/127.0.0.1:1", "--token", "t"],
         ("zenoh", "feature")),
        ("rejoin-no-connect", ["--study", "bi-serve", "--index", "0", "--rejoin"], ("connect",)),
        ("grace=u64max", ["--study", "bi-serve", "--index", "0", "--grace", U64_MAX], ("grace",)),
        ("grace=-1", ["--study", "bi-serve", "--index", "0", "--grace", "-1"], ("grace",)),
        ("grace=over-a-year", ["--study", "bi-serve", "--index", "0", "--grace", "31536001"], ("grace",)),
    ]:
        add(f"serve-{tag}", [*sv, *args, "--root", "iox"], cause=cause)
    add("serve-root-file", [*sv, "--study", "bi-serve", "--index", "0", "--root", "afile"], cause=("afile", "root"),
        setup=files(afile="x"), unchanged=("afile",))
    add("serve-root-non-utf8", [*sv, "--study", "bi-serve", "--index", "0", "--root", b"r\xff"], expect="either",
        cause=("root", "UTF"), forbid=("MaximumLength",))
    # Two workers with one index in a running study: the second is refused, naming the index.
    add("serve-duplicate-index",
        ["worker", "serve", "--study", "{study}", "--root", "{root}", "--index", "0", "--connect-timeout", "5"],
        cause=("index", "already", "in use", "duplicate"),
        background=(
            (["coordinator", "grid", "--workers", "0", "--worker-wait", "25", "--quiet", "--vary", "K1=0.5:1.0",
              "--vary", "K2=0:0.6", "--n", "400", "-o", "g.csv", "--study", "{study}", "--root", "{root}"], 1.0),
            (["worker", "serve", "--study", "{study}", "--root", "{root}", "--index", "0"], 1.5),
        ))


# ---------------------------------------------------------------------------------------
# coordinator design / grid / merge
# ---------------------------------------------------------------------------------------


def design_cases() -> None:
    d = ["coordinator", "design"]
    for tag, args, cause in [
        ("n=0", ["--n", "0", "--lower", "0", "--upper", "1"], ("--n", r"\bn\b")),
        ("n=-1", ["--n", "-1", "--lower", "0", "--upper", "1"], ("--n",)),
        ("n=u64max", ["--n", U64_MAX, "--lower", "0", "--upper", "1"], ("--n", r"\bn\b")),
        ("n=empty", ["--n", "", "--lower", "0", "--upper", "1"], ("--n",)),
        ("n-twice", ["--n", "3", "--n", "4", "--lower", "0", "--upper", "1"], ("--n",)),
        ("n-missing", ["--lower", "0", "--upper", "1"], ("--n",)),
        ("inverted", ["--n", "5", "--lower", "1", "--upper", "0"], ("bound", "lower", "upper")),
        ("equal", ["--n", "5", "--lower", "1", "--upper", "1"], ("bound", "lower", "upper")),
        ("lower=NaN", ["--n", "5", "--lower", "NaN", "--upper", "1"], ("bound", "lower", "NaN")),
        ("upper=inf", ["--n", "5", "--lower", "0", "--upper", "inf"], ("bound", "upper", "inf")),
        ("lengths-differ", ["--n", "5", "--lower", "0,0", "--upper", "1"], ("lower", "upper")),
        ("lower=empty", ["--n", "5", "--lower", "", "--upper", "1"], ("lower",)),
        ("lower=text", ["--n", "5", "--lower", "a", "--upper", "1"], ("lower",)),
        ("lower=unicode-minus", ["--n", "5", "--lower", "−1", "--upper", "1"], ("lower",)),
    ]:
        add(f"design-{tag}", [*d, *args], cause=cause)
    add("design-control", [*d, "--n", "5", "--lower", "0,0", "--upper", "1,1"], expect="accept")


def grid_cases() -> None:
    base = [*GRID, "-o", "out.csv"]
    box = ["--vary", "K1=0.5:1.0", "--vary", "K2=0:0.6", "--n", "2", "--no-lle"]

    def g(tag: str, args: list[Arg], cause, **kw) -> None:
        kw.setdefault("no_files", GRID_OUT)
        add(f"grid-{tag}", [*base, *args], cause=cause, iox=True, **kw)

    # --model: the problem file of a model of one's own (issue 25)
    mtab = '[model]\ncommand = ["python3", "m.py"]\noutputs = ["f"]\n'
    for tag, text, cause in [
        ("no-model-table", 'preset = "P1"\n', ("[model]",)),
        ("empty-command", '[model]\ncommand = []\noutputs = ["f"]\n[vary]\nx = [0, 1]\n', ("command",)),
        ("no-outputs", '[model]\ncommand = ["a"]\noutputs = []\n[vary]\nx = [0, 1]\n', ("output",)),
        ("bad-bounds", mtab + "[vary]\nx = [1, 0]\n", ("lower < upper",)),
        ("bad-protocol", mtab + 'protocol = "sometimes"\n[vary]\nx = [0, 1]\n', ("persistent",)),
        ("param-uncovered", mtab + 'params = ["x", "y"]\n[vary]\nx = [0, 1]\n', ("y",)),
        ("unknown-key", mtab + "colour = 1\n[vary]\nx = [0, 1]\n", ("colour",)),
        ("output-named-status", '[model]\ncommand = ["a"]\noutputs = ["status"]\n[vary]\nx = [0, 1]\n',
         ("status",)),
    ]:
        g(f"model-{tag}", ["--model", "m.toml", "--n", "2"], cause, setup=files(m_dot_toml=text))
    g("model-missing-file", ["--model", "nope.toml", "--n", "2"], ("nope.toml",))
    g("model-with-set", ["--model", "m.toml", "--set", "K1=0.5", "--n", "2"], ("--set",),
      setup=files(m_dot_toml=mtab + "[vary]\nx = [0, 1]\n"))
    g("model-with-vary", ["--model", "m.toml", "--vary", "x=0:1"], ("--vary", "--model"),
      setup=files(m_dot_toml=mtab + "[vary]\nx = [0, 1]\n"))

    # --vary: syntax, bounds, names (the K2 range and the cheap settings stay as in `box`)
    rest = ["--vary", "K2=0:0.6", "--n", "2", "--no-lle"]
    # The cause is the parameter or the --vary flag.
    for tag, v, cause in [
        ("inverted", "K1=1.0:0.5", ("K1",)), ("empty-range", "K1=0.5:0.5", ("K1",)),
        ("no-colon", "K1=0.5", ("K1", "NAME=LO:HI")), ("no-equals", "K1", ("K1", "NAME=LO:HI")),
        ("unknown-name", "Foo=0:1", ("Foo",)), ("no-name", "=0:1", ("vary", "name", "=0:1", "parameter ''")),
        ("NaN", "K1=NaN:1", ("K1",)), ("inf", "K1=0.5:inf", ("K1",)), ("text", "K1=a:b", ("K1",)),
        ("three-bounds", "K1=0.5:0.7:1.0", ("K1",)), ("no-lo", "K1=:1", ("K1",)),
        ("fullwidth", "K1=０.５:1", ("K1",)), ("1e300", "K1=0.5:1e300", ("K1",)),
        ("empty", "", ("vary",)), ("non-utf8", b"K1=0.5:\xff", ("vary", "UTF", "K1")),
    ]:
        g(f"vary-{tag}", ["--vary", v, *rest], cause + ("--vary",))
    for tag, v, cause in [
        ("Omega-negative", "Omega=-1:1", ("Omega", "Ω")), ("Omega-zero", "Omega=0:1", ("Omega", "Ω")),
        ("K2-1e29", "K2=0:1e29", ("K2",)), ("z_max", "z_max=0:1", ("z_max",)),
    ]:
        g(f"vary-{tag}", ["--vary", "K1=0.5:1.0", "--vary", v, "--n", "2", "--no-lle"], cause)
    # K1 is the cubic stiffness: negative values are refused (K2, the linear one, may be < 0).
    g("vary-K1-negative", ["--vary", "K1=-1:0", *rest], ("K1",))
    g("vary-twice", ["--vary", "K1=0.5:1.0", *box], ("K1", "twice"))
    g("vary-alias-twice", ["--vary", "Omega=0.5:0.9", "--vary", "Ω=0.5:0.9", "--n", "2", "--no-lle"],
      ("Omega", "Ω"))
    g("vary-none", ["--n", "2", "--no-lle"], ("vary", "points"))
    # --n, --design
    for v in ["0", "-1", U64_MAX, "1e3", ""]:
        g(f"n={v or 'empty'}", [*box[:4], "--no-lle", "--n", v], ("--n", r"\bn\b", "points"))
    g("regular-huge", [*box[:4], "--design", "regular", "--n", "100000000", "--no-lle"],
      ("--n", r"\bn\b", "points", "large"))
    g("design=bogus", [*box, "--design", "bogus"], ("design",))
    # --shard
    for v in ["0/2", "3/2", "1/0", "abc", "-1/2", "1/2/3", "", f"1/{U64_OVER}", "2/1", "½"]:
        g(f"shard={v or 'empty'}", [*box, "--shard", v], ("shard",))
    g("shard-twice", [*box, "--shard", "1/2", "--shard", "2/2"], ("shard",))
    # --set
    for tag, sets, cause in [
        ("Omega-twice", ["Omega=0.6", "Omega=0.9"], ("Omega", "twice", "once")),
        ("Omega-alias", ["Omega=0.6", "Ω=0.9"], ("Omega", "Ω")),
        ("Omega=NaN", ["Omega=NaN"], ("Omega",)), ("Omega=0", ["Omega=0"], ("Omega", "Ω")),
        ("K2=1e29", ["K2=1e29"], ("K2",)), ("K1=0,K2<0", ["K1=0", "K2=-0.1"], ("K1", "K2")),
        ("unknown", ["Foo=1"], ("Foo",)), ("set-and-varied", ["K1=0.6"], ("K1",)),
        ("non-utf8", [b"Omega=\xff"], ("Omega", "UTF", "set")),
    ]:
        g(f"set-{tag}", [*box, *[x for s in sets for x in ("--set", s)]], cause)
    # evaluation settings
    lle_box = box[:-1]  # with the Lyapunov exponent
    for tag, args, cause in [
        ("rtol=NaN", [*box, "--rtol", "NaN"], ("rtol",)),
        ("t-average=1e300", [*lle_box, "--t-average", "1e300"], ("t.average",)),
        ("window-end=1e300", [*box, "--window-end", "1e300"], ("window",)),
        ("threshold=0", [*box, "--threshold", "0"], ("threshold",)),
        ("no-lle+lle-method", [*box, "--lle-method", "paper"], ("no.lle", "lle.method")),
        ("lle-method=tangent", [*lle_box, "--lle-method", "tangent"], ("tangent",)),
        ("map-step-perturbation", [*lle_box, "--map-step", "0.01"], ("map.step",)),
        ("delta=-1", [*lle_box, "--delta", "-1"], ("delta", "δ")),
        ("blocks=0", [*lle_box, "--blocks", "0"], ("blocks",)),
    ]:
        g(tag, args, cause)
    # how the workers run
    for tag, args, cause in [
        ("task-timeout=1e300", ["--task-timeout", "1e300"], flag_cause("--task-timeout")),
        ("task-timeout=0", ["--task-timeout", "0"], flag_cause("--task-timeout")),
        ("task-timeout=-1", ["--task-timeout", "-1"], flag_cause("--task-timeout")),
        ("task-timeout=NaN", ["--task-timeout", "NaN"], flag_cause("--task-timeout")),
        ("task-timeout=inf", ["--task-timeout", "inf"], flag_cause("--task-timeout")),
        ("task-timeout=empty", ["--task-timeout", ""], flag_cause("--task-timeout")),
        ("max-attempts=0", ["--max-attempts", "0"], flag_cause("--max-attempts")),
        ("max-attempts=u32-over", ["--max-attempts", U32_OVER], flag_cause("--max-attempts")),
        ("max-in-flight=0", ["--max-in-flight", "0"], flag_cause("--max-in-flight")),
        ("max-in-flight=1e6", ["--max-in-flight", "1000000"], flag_cause("--max-in-flight")),
        ("workers=65", ["--workers", "65"], flag_cause("--workers")),
        ("workers=u64max", ["--workers", U64_MAX], flag_cause("--workers")),
        ("workers=-1", ["--workers", "-1"], flag_cause("--workers")),
        ("worker-bin-missing", ["--worker-bin", "nope"], ("nope",)),
        ("listen-no-token", ["--listen", "tcp/127.0.0.1:7447"], ("token",)),
        ("listen-no-zenoh", ["--listen", "tcp/127.0.0.1:7447", "--token", "t"], ("zenoh", "feature")),
        ("grace=u64max", ["--grace", U64_MAX], flag_cause("--grace")),
        ("grace=over-a-year", ["--grace", "31536001"], ("--grace", "year")),
        ("remote-heartbeat=0", ["--remote-heartbeat-timeout", "0"], ("--remote-heartbeat-timeout",)),
        ("remote-heartbeat=0.5", ["--remote-heartbeat-timeout", "0.5"], ("--remote-heartbeat-timeout",)),
        ("remote-heartbeat=nan", ["--remote-heartbeat-timeout", "nan"], ("--remote-heartbeat-timeout",)),
        ("remote-heartbeat=inf", ["--remote-heartbeat-timeout", "inf"], ("--remote-heartbeat-timeout",)),
        ("remote-heartbeat=-1", ["--remote-heartbeat-timeout", "-1"], flag_cause("--remote-heartbeat-timeout")),
        ("unknown-flag", ["--bogus"], ("bogus",)),
        ("positional", ["extra"], ("extra", "unexpected")),
    ]:
        g(tag, [*box, *args], cause)
    g("worker-bin-dir", [*box, "--worker-bin", "adir"], ("adir", "worker"), setup=mkdir("adir"))
    g("worker-bin-text", [*box, "--worker-bin", "wb.txt"], ("wb.txt", "worker", "exec", "permission"),
      setup=files(wb_dot_txt="not a program\n"))
    # A program that is not a worker: the failure must say the workers did not start.
    g("worker-bin-true", [*box, "--worker-bin", "/bin/true", "--worker-wait", "5"], ("worker",), no_files=())
    add("grid-worker-wait=u64max", [*base, *box, "--worker-wait", U64_MAX], expect="either", iox=True,
        no_files=GRID_OUT)
    # iceoryx2 namespace (given explicitly: no automatic --root/--study)
    for tag, args, cause in [
        ("study=empty", ["--study", ""], ("study",)),
        ("study=slash", ["--study", "a/b"], ("study",)),
        ("study=33-chars", ["--study", "y" * 33], ("study",)),
        ("study=non-utf8", ["--study", b"s\xff"], ("study", "UTF")),
    ]:
        add(f"grid-{tag}", [*base, *box, "--root", "iox", *args], cause=cause, no_files=GRID_OUT)
    add("grid-root-file", [*base, *box, "--root", "afile", "--study", "{study}"], cause=("afile", "root"),
        setup=files(afile="x"), unchanged=("afile",), no_files=GRID_OUT)
    add("grid-root-non-utf8", [*base, *box, "--root", b"r\xff", "--study", "{study}"], expect="either",
        cause=("root", "UTF"), forbid=("MaximumLength",), no_files=GRID_OUT)
    # --points files
    pts = ["--points", "pts.csv", "--no-lle"]
    for tag, content, cause in [
        ("empty", "", ("pts.csv", "empty", "header")),
        ("header-only", "K1,K2\n", ("pts.csv", "no points", "empty")),
        ("unknown-column", "Foo,K2\n0.5,0.1\n", ("Foo",)),
        ("duplicate-column", "K1,K1\n0.5,0.6\n", ("K1",)),
        ("alias-duplicate-column", "Omega,Ω\n0.5,0.6\n", ("Omega", "Ω")),
        ("text-value", "K1,K2\nabc,0.1\n", ("abc", "K1", "line", "row")),
        ("NaN-value", "K1,K2\nNaN,0.1\n", ("NaN", "K1")),
        ("inf-value", "K1,K2\n0.5,inf\n", ("inf", "K2")),
        ("too-many-columns", "K1,K2\n0.5,0.1,0.3\n", ("column", "field", "row", "line")),
        ("too-few-columns", "K1,K2\n0.5\n", ("column", "field", "row", "line")),
        ("empty-value", "K1,K2\n0.5,\n", ("K2", "value", "row", "line")),
        ("Omega-zero", "Omega\n0\n", ("Omega", "Ω")),
        ("K2-1e29", "K1,K2\n0.5,1e29\n", ("K2",)),
        ("set-and-column", "Omega\n0.6\n", ("Omega",)),
        ("binary", GARBAGE, ("pts.csv", "UTF", "header")),
        ("non-utf8", b"K1,K2\n0.5,0.1\xff\n", ("pts.csv", "UTF", "line")),
        ("header-non-utf8", b"K\xff1,K2\n0.5,0.1\n", ("pts.csv", "UTF", "header")),
    ]:
        extra = ["--set", "Omega=0.6"] if tag == "set-and-column" else []
        g(f"points-{tag}", [*pts, *extra], cause, setup=write("pts.csv", content), unchanged=("pts.csv",))
    g("points-missing", pts, ("pts.csv",))
    g("points-dir", pts, ("pts.csv",), setup=mkdir("pts.csv"))
    g("points-and-vary", [*pts, "--vary", "K1=0.5:1.0"], ("vary", "points"), setup=write("pts.csv", "K1\n0.5\n"))
    add("grid-points-is-out", [*GRID, "-o", "pts.csv", *pts], cause=("pts.csv", "points"), iox=True,
        setup=write("pts.csv", "K1,K2\n0.5,0.1\n"), unchanged=("pts.csv",),
        no_files=("pts.csv.settings.json", "pts.csv.lock"))
    add("grid-points-non-utf8-path", [*base, "--points", b"p\xff.csv", "--no-lle"], expect="either", iox=True,
        setup=write(b"p\xff.csv", "K1,K2\n0.5,0.1\n"), no_files=GRID_OUT)
    add("grid-points-control-alias", [*base, *pts], expect="accept", iox=True,
        setup=write("pts.csv", "Ω,K1\n0.6,0.5\n0.7,0.8\n"))
    # -o paths
    for tag, out, setup, cause, nf in [
        ("empty", "", None, ("out", "path", "file"), ()),
        ("dir", "adir", mkdir("adir"), ("adir",), ("adir.settings.json", "adir.lock")),
        ("missing-dir", "nodir/out.csv", None, ("nodir",), ("nodir",)),
        ("under-file", "afile/out.csv", files(afile="x"), ("afile",), ()),
        ("unwritable", "/proc/bad-inputs-nowhere/out.csv", None, ("bad-inputs-nowhere", "/proc"), ()),
    ]:
        add(f"grid-out-{tag}", [*GRID, "-o", out, *box], cause=cause, iox=True, setup=setup, no_files=nf)
    add("grid-out-non-utf8", [*GRID, "-o", b"o\xff.csv", *box], expect="either", iox=True,
        no_files=(b"o\xff.csv", b"o\xff.csv.lock", b"o\xff.csv.settings.json"))
    # -o an existing file that is not this grid's output: refused, untouched, no record left
    BOX4 = BOX  # the fixture's own plan
    add("grid-out-not-a-grid", [*GRID, "-o", "out.csv", *BOX4], cause=("out.csv", "header", "grid"), iox=True,
        setup=files(out_dot_csv="name,value\nfoo,1\n"), unchanged=("out.csv",),
        no_files=("out.csv.settings.json",))
    add("grid-out-no-settings-record", [*GRID, "-o", "grid.csv", *BOX4], cause=("settings", "record"), iox=True,
        fixtures=("grid",), setup=remove("grid.csv.settings.json"), unchanged=("grid.csv",),
        no_files=("grid.csv.settings.json",))
    add("grid-out-other-Omega", [*GRID, "-o", "grid.csv", *BOX4[:-1], "Omega=0.9"], cause=("Omega",), iox=True,
        fixtures=("grid",), unchanged=("grid.csv", "grid.csv.settings.json"))
    add("grid-out-row-status-bogus", [*GRID, "-o", "grid.csv", *BOX4], cause=("status", "bogus"), iox=True,
        fixtures=("grid",), setup=replace("grid.csv", ",ok,", ",bogus,"), unchanged=("grid.csv",))
    add("grid-out-row-cut", [*GRID, "-o", "grid.csv", *BOX4], cause=("row", "line", "column", "field", "value"),
        iox=True, fixtures=("grid",), unchanged=("grid.csv",),
        setup=edit("grid.csv", lambda ls: [ls[0], ",".join(ls[1].split(",")[:3]), *ls[2:]]))
    add("grid-out-row-edited-coordinate", [*GRID, "-o", "grid.csv", *BOX4],
        cause=("coordinat", "K1", "plan", "point"), iox=True, fixtures=("grid",),
        setup=replace("grid.csv", "\n1,0.75,", "\n1,0.76,"), unchanged=("grid.csv",))
    add("grid-out-settings-garbage", [*GRID, "-o", "grid.csv", *BOX4], cause=("settings",), iox=True,
        fixtures=("grid",), setup=files(grid_dot_csv_dot_settings_dot_json="{not json"),
        unchanged=("grid.csv", "grid.csv.settings.json"))
    add("grid-out-rerun-control", [*GRID, "-o", "grid.csv", *BOX4], expect="accept", iox=True, fixtures=("grid",))
    add("grid-control", [*base, *box], expect="accept", iox=True)

    # A second writer of one output, directly and through links (a background grid holds it)
    holder = (["coordinator", "grid", "--workers", "1", "--quiet", "--vary", "K1=0.5:1.0", "--vary", "K2=0:0.6",
               "--n", "300", "-o", "sl.csv", "--study", "{study}b", "--root", "{root}"], 0.5)
    # (its output and settings record exist once its first row is in: wait for that row)
    def hardlink(d: Path) -> None:
        # The settings record too, so that only the lock stands between the two writers.
        os.link(d / "sl.csv", d / "hard.csv")
        os.link(d / "sl.csv.settings.json", d / "hard.csv.settings.json")

    for tag, out, late in [("same-path", "sl.csv", None), ("symlink", "link.csv", symlink("sl.csv", "link.csv")),
                           ("hardlink", "hard.csv", hardlink)]:
        argv = ["coordinator", "grid", "--workers", "1", "--quiet", "--vary", "K1=0.5:1.0", "--vary", "K2=0:0.6",
                "--n", "300", "-o", out]
        add(f"grid-second-writer-{tag}", argv, cause=("being written", "lock", "held", "in use", r"\bpid\b"),
            iox=True,
            background=(holder,), wait_for="sl.csv.settings.json", late_setup=late)


def merge_cases() -> None:
    m = ["coordinator", "merge", "-o", "merged.csv"]
    out = ("merged.csv", "merged.csv.settings.json", "merged.csv.lock")
    parts = ("part-1", "part-2")

    def mg(tag: str, args: list[Arg], cause, setup=None, **kw) -> None:
        kw.setdefault("no_files", out)
        kw.setdefault("fixtures", parts)
        add(f"merge-{tag}", [*m, *args], cause=cause, setup=setup, **kw)

    both = ["part-1.csv", "part-2.csv"]
    add("merge-control", [*m, *both], expect="accept", fixtures=parts)
    mg("one-missing", ["part-1.csv"], ("shard", "missing", "incomplete"))
    mg("doubled", ["part-1.csv", "part-1.csv"], ("shard", "twice", "double", "duplicate"))
    mg("edited-coordinate", both, ("coordinat", "K1", "plan", "point"),
       replace("part-1.csv", "\n2,0.625,", "\n2,0.63,"), unchanged=both)
    mg("row-cut-to-coordinates", both, ("row", "line", "column", "field", "value"),
       edit("part-1.csv", lambda ls: [ls[0], ",".join(ls[1].split(",")[:3]), *ls[2:]]), unchanged=both)
    mg("status-bogus", both, ("status", "bogus"), replace("part-2.csv", ",ok,", ",bogus,"), unchanged=both)
    mg("ok-without-value", both, ("sticking_time", "value", "missing"),
       edit("part-2.csv", lambda ls: [ls[0], re.sub(r"(,ok,)[^,]*", r"\1", ls[1]), *ls[2:]]), unchanged=both)
    mg("value-text", both, ("sticking_time", "value", "abc"),
       edit("part-2.csv", lambda ls: [ls[0], re.sub(r"(,ok,)[^,]*", r"\1abc", ls[1]), *ls[2:]]), unchanged=both)
    mg("settings-missing", both, ("settings",), remove("part-2.csv.settings.json"))
    # The CSV itself is missing (its settings record is there): the message names the CSV.
    mg("csv-missing", both, (r"part-1\.csv(?!\.settings)",), remove("part-1.csv"),
       forbid=("settings record", "no settings"))
    mg("wrong-header", both, ("header", "column"), replace("part-2.csv", "id,K1,K2", "ident,K1,K2"))
    mg("header-columns-swapped", both, ("header", "column", "K1", "K2"),
       replace("part-2.csv", "id,K1,K2", "id,K2,K1"))
    mg("empty-file", both, ("part-2.csv", "empty", "header"), write("part-2.csv", ""))
    mg("binary-garbage", both, ("part-2.csv", "UTF", "header"), write("part-2.csv", GARBAGE))
    mg("out-exists", both, ("merged.csv", "exists"), files(merged_dot_csv="keep me\n"),
       unchanged=("merged.csv",), no_files=("merged.csv.settings.json",))
    add("merge-out-is-input", ["coordinator", "merge", "-o", "part-1.csv", *both],
        cause=("part-1.csv", "exists", "input"), fixtures=parts, unchanged=both,
        no_files=("part-1.csv.lock",))
    add("merge-out-dir", ["coordinator", "merge", "-o", "adir", *both], cause=("adir",), fixtures=parts,
        setup=mkdir("adir"), no_files=("adir.settings.json",))
    add("merge-out-empty", ["coordinator", "merge", "-o", "", *both], cause=("out", "path", "file"), fixtures=parts)
    add("merge-out-missing-dir", ["coordinator", "merge", "-o", "nodir/m.csv", *both], cause=("nodir",),
        fixtures=parts, no_files=("nodir",))
    add("merge-out-non-utf8", ["coordinator", "merge", "-o", b"m\xff.csv", *both], expect="either",
        fixtures=parts, no_files=(b"m\xff.csv", b"m\xff.csv.settings.json", b"m\xff.csv.lock"))
    mg("other-plan", ["part-1.csv", "other-2.csv"], ("plan", "shard", "points"), fixtures=("part-1", "other-2"))
    mg("settings-garbage", both, ("settings", "part-2"), write("part-2.csv.settings.json", "{oops"))
    mg("settings-other-Omega", both, ("Omega", "settings", "differ"),
       replace("part-2.csv.settings.json", '"Omega": 0.6', '"Omega": 0.9'))
    mg("duplicate-row", both, ("duplicate", "twice", "id", "row"),
       edit("part-1.csv", lambda ls: [*ls[:2], ls[1], *ls[2:]]))

    def move_row(d: Path) -> None:
        # id 1 belongs to shard 2/2: copy it into shard 1's file as well.
        p1, p2 = d / "part-1.csv", d / "part-2.csv"
        row = p2.read_text().split("\n")[1]
        text = p1.read_text()
        p1.write_text(text + ("" if text.endswith("\n") else "\n") + row + "\n")

    mg("row-of-other-shard", both, ("shard", "id", "row", "belong"), move_row)
    mg("torn-last-line", both, ("torn", "incomplete", "row", "line", "missing", "of its"),
       lambda d: (d / "part-2.csv").write_text((d / "part-2.csv").read_text().rstrip("\n")[:-12]))
    mg("row-removed", both, ("incomplete", "missing", "rows", "points"),
       edit("part-2.csv", lambda ls: [ls[0], *ls[2:]]))
    # A missing or wrong shard path is named itself, not as its missing settings record.
    mg("shard-missing-file", ["part-1.csv", "part-9.csv"], (r"part-9\.csv(?!\.settings)",),
       forbid=("settings record",))
    mg("shard-is-dir", ["part-1.csv", "adir"], (r"adir(?!\.settings)",), mkdir("adir"), forbid=("settings record",))
    mg("unsharded-with-shard", ["part-1.csv", "grid.csv"], ("shard", "plan"), fixtures=("part-1", "grid"))
    add("merge-shard-non-utf8-path", [*m, "part-1.csv", b"p\xff.csv"], expect="either", fixtures=parts,
        setup=chain(rename_bytes("part-2.csv", b"p\xff.csv"),
                    rename_bytes("part-2.csv.settings.json", b"p\xff.csv.settings.json")), no_files=out)


# ---------------------------------------------------------------------------------------
# coordinator run / resume / reference / compare / bench-classify
# ---------------------------------------------------------------------------------------


def run_cases() -> None:
    good = files(good_dot_toml=GOOD_TOML)
    lle = files(lle_dot_toml=LLE_TOML)
    base = [*RUN, "-o", "study"]

    def r(tag: str, args: list[Arg], cause, problem: str = "good.toml", **kw) -> None:
        kw.setdefault("no_files", STUDY_OUT)
        kw.setdefault("setup", chain(good, lle))
        add(f"run-{tag}", [*base, "--problem", problem, *args], cause=cause, iox=True, **kw)

    add("run-control", [*base, "--problem", "good.toml"], expect="accept", iox=True, setup=good)
    add("run-control-lle", [*base, "--problem", "lle.toml"], expect="accept", iox=True, setup=lle)
    # A regression sampler on an LLE problem is a legitimate design (the sign map is then
    # scored from a global fit, a peer of the classification samplers): accepted.
    add("run-control-eigf-on-lle", [*base, "--problem", "lle.toml", "--sampler", "eigf"],
        expect="accept", iox=True, setup=lle)
    # A study over a model of one's own (issue 25): a persistent Python program, f = x + y.
    mprog = ("import json, sys\nfor line in sys.stdin:\n    q = json.loads(line)\n"
             "    p = q['params']\n    print(json.dumps({'id': q['id'], 'outputs': {'f': p['x'] + p['y']}}), flush=True)\n")
    mhead = '[model]\ncommand = ["python3", "m.py"]\noutputs = ["f"]\n[vary]\nx = [0, 1]\ny = [0, 1]\n'
    mstudy = '[study]\nsampler = "tplhd"\nbudget = 4\ninitial = 4\n'
    add("run-control-model", [*base, "--problem", "m.toml"], expect="accept", iox=True,
        setup=files(m_dot_py=mprog, m_dot_toml=mhead + '[learn]\nclassify_at = 1.0\n' + mstudy))
    for tag, text, args, cause in [
        ("learn-unknown-output", mhead + '[learn]\noutput = "g"\n' + mstudy, [], ("learn.output", '"g"', "f")),
        ("learn-classify-nan", mhead + '[learn]\nclassify_at = nan\n' + mstudy, [], ("classify_at", "finite")),
        ("learn-unknown-key", mhead + '[learn]\nlevel = 1.0\n' + mstudy, [], ("level",)),
        ("learn-without-model", GOOD_TOML + '[learn]\nclassify_at = 1.0\n', [], ("learn", "model")),
        ("model-with-preset", 'preset = "P1"\n' + mhead, [], ("preset", "oscillator")),
        ("model-with-qoi", 'qoi = "lle"\n' + mhead, [], ("qoi", "oscillator")),
        ("model-with-evaluation", mhead + '[evaluation]\nrtol = 1e-6\n', [], ("evaluation", "oscillator")),
        ("model-classifier-on-regression", mhead + mstudy, ["--sampler", "mivor"], ("mivor", "classify_at")),
        ("model-lle-method", mhead + '[learn]\nclassify_at = 1.0\n' + mstudy, ["--lle-method", "paper"],
         ("--lle-method", "another model")),
        ("model-param-uncovered", mhead.replace("outputs", 'params = ["x", "y", "z"]\noutputs'), [], ("z",)),
    ]:
        r(tag, args, cause, problem="m.toml", setup=files(m_dot_py=mprog, m_dot_toml=text))
    # --problem
    r("problem=P9", [], ("P9",), problem="P9")
    r("problem=empty", [], ("problem",), problem="")
    r("problem-missing-file", [], ("nope.toml",), problem="nope.toml")
    r("problem-is-dir", [], ("dir.toml",), problem="dir.toml", setup=mkdir("dir.toml"))
    add("run-problem-non-utf8-path", [*base, "--problem", b"p\xff.toml"], expect="either", iox=True,
        setup=write(b"p\xff.toml", GOOD_TOML), no_files=STUDY_OUT)
    add("run-problem-non-utf8-name", [*base, "--problem", b"P\xff"], cause=("problem", "UTF", "P"),
        iox=True, no_files=STUDY_OUT)
    # choices
    for tag, args, cause, problem in [
        ("sampler=bogus", ["--sampler", "bogus"], ("bogus", "sampler"), "good.toml"),
        ("sampler=empty", ["--sampler", ""], ("sampler",), "good.toml"),
        ("sampler=unicode", ["--sampler", "mivör"], ("mivör", "sampler"), "good.toml"),
        ("sampler-mivor-on-sticking", ["--sampler", "mivor"], ("mivor", "sampler", "sticking"), "good.toml"),
        ("sampler-u-on-sticking", ["--sampler", "u"], ("sampler", "sticking", "classification"), "good.toml"),
        ("mode=turbo", ["--mode", "turbo"], ("mode", "turbo"), "good.toml"),
        ("crowding=x", ["--crowding", "x"], ("crowding",), "good.toml"),
        ("nugget=x", ["--nugget", "x"], ("nugget",), "good.toml"),
        ("fit-objective=x", ["--fit-objective", "x"], ("fit.objective",), "good.toml"),
        ("kernel=x", ["--kernel", "x"], ("kernel",), "good.toml"),
    ]:
        r(tag, args, cause, problem=problem)
    # sizes
    for flag, vals in [("--budget", ["0", "-1", "1e12", "", "3", U64_MAX, "1000000000000"]),
                       ("--initial", ["0", "1", "-1", "1e8"]),
                       ("--seed", ["-1", U64_OVER, "NaN"]),
                       ("--batch", ["0", "-1"]),
                       ("--repeat", ["0", "-1", U64_MAX]),
                       ("--reference-size", ["0", "1"])]:
        for v in vals:
            cause = flag_cause(flag) + (("reference_size",) if flag == "--reference-size" else ())
            r(f"{flag.lstrip('-')}={v or 'empty'}", [flag, v], cause)
    r("initial=1e8-integer", ["--initial", "100000000", "--budget", "100000000"], ("initial", "budget"))
    for v in ["0", "-1", "NaN", "0.5", "inf", "1e300"]:
        r(f"stop-at={v}", ["--stop-at", v], flag_cause("--stop-at"), problem="lle.toml")
    r("stop-at-on-sticking", ["--stop-at", "0.01"], flag_cause("--stop-at"))
    # estimator
    for tag, args, cause, problem in [
        ("lle-method-on-sticking", ["--lle-method", "paper"], ("lle.method", "sticking", "LLE"), "good.toml"),
        ("lle-method=tangent", ["--lle-method", "tangent"], ("tangent", "Jacobian"), "lle.toml"),
        ("delta=0", ["--delta", "0"], ("delta", "δ"), "lle.toml"),
        ("delta=NaN", ["--delta", "NaN"], ("delta", "δ"), "lle.toml"),
        ("delta=-1", ["--delta", "-1"], ("delta", "δ"), "lle.toml"),
        ("map-step-perturbation", ["--map-step", "0.01"], ("map.step",), "lle.toml"),
        ("map-step=0", ["--lle-method", "paper", "--map-step", "0"], ("map.step",), "lle.toml"),
        ("map-step=1e300", ["--lle-method", "paper", "--map-step", "1e300"], ("map.step",), "lle.toml"),
    ]:
        r(tag, args, cause, problem=problem)
    # how the workers run
    for tag, args, cause in [
        ("task-timeout=1e300", ["--task-timeout", "1e300"], flag_cause("--task-timeout")),
        ("task-timeout=0", ["--task-timeout", "0"], flag_cause("--task-timeout")),
        ("task-timeout=NaN", ["--task-timeout", "NaN"], flag_cause("--task-timeout")),
        ("task-timeout=inf", ["--task-timeout", "inf"], flag_cause("--task-timeout")),
        ("max-attempts=0", ["--max-attempts", "0"], flag_cause("--max-attempts")),
        ("max-in-flight=0", ["--max-in-flight", "0"], flag_cause("--max-in-flight")),
        ("workers=65", ["--workers", "65"], flag_cause("--workers")),
        ("worker-bin-missing", ["--worker-bin", "nope"], ("nope",)),
        ("listen-no-zenoh", ["--listen", "tcp/127.0.0.1:7447", "--token", "t"], ("zenoh", "feature")),
        ("unknown-flag", ["--budgett", "5"], ("budgett",)),
        ("positional", ["extra"], ("extra", "unexpected")),
    ]:
        r(tag, args, cause)
    add("run-worker-wait=u64max", [*base, "--problem", "good.toml", "--worker-wait", U64_MAX], expect="either",
        iox=True, setup=good, no_files=STUDY_OUT)
    for tag, args, cause in [("study=empty", ["--study", ""], ("study",)),
                             ("study=space", ["--study", "a b"], ("study",))]:
        add(f"run-{tag}", [*base, "--problem", "good.toml", "--root", "iox", *args], cause=cause, setup=good,
            no_files=STUDY_OUT)
    add("run-root-file", [*base, "--problem", "good.toml", "--root", "afile", "--study", "{study}"],
        cause=("afile", "root"), setup=chain(good, files(afile="x")), no_files=STUDY_OUT, unchanged=("afile",))
    # -o
    runo = [*RUN, "--problem", "good.toml"]
    for tag, out, setup, cause, nf in [
        ("empty", "", None, ("out", "path", "director"), ()),
        ("file", "afile", files(afile="x"), ("afile",), ()),
        ("under-file", "afile/study", files(afile="x"), ("afile",), ()),
        ("unwritable", "/proc/bad-inputs-nowhere/study", None, ("bad-inputs-nowhere", "/proc"), ()),
    ]:
        add(f"run-out-{tag}", [*runo, "-o", out], cause=cause, iox=True,
            setup=chain(good, setup) if setup else good, no_files=nf,
            unchanged=("afile",) if setup else ())
    add("run-out-non-utf8", [*runo, "-o", b"st\xffudy"], expect="either", iox=True, setup=good,
        no_files=(b"st\xffudy",))
    add("run-out-existing-study", [*runo, "-o", "study"], cause=("resume", "journal", "study"), iox=True,
        fixtures=("study",), setup=good, unchanged=("study/journal.jsonl",))
    # --reference
    r("reference-missing", ["--reference", "nope.csv"], ("nope.csv",))
    r("reference-empty", ["--reference", ""], ("reference",))
    r("reference-dir", ["--reference", "adir"], ("adir",), setup=chain(good, mkdir("adir")))
    r("reference-garbage", ["--reference", "ref.csv"], ("ref.csv", "header"),
      setup=chain(good, write("ref.csv", GARBAGE)))
    r("reference-other-Omega", ["--reference", "grid-o9.csv"], ("Omega", "settings", "fixed"),
      fixtures=("grid-o9",))
    r("reference-other-box", ["--reference", "grid-box.csv"], ("box", "bound", "range", "K1", "K2"),
      fixtures=("grid-box",))
    r("reference-no-settings-record", ["--reference", "grid.csv"], ("settings", "record"),
      fixtures=("grid",), setup=chain(good, remove("grid.csv.settings.json")))
    add("run-reference-control", [*RUN[:2], "--workers", "1", "--quiet", "--cache", "cache", "-o", "study",
                                  "--problem", "good.toml", "--reference", "grid.csv"],
        expect="accept", iox=True, fixtures=("grid",), setup=good)

    # Problem files: each a GOOD_TOML (or LLE_TOML) with one defect.
    def t(tag: str, text: str | bytes, cause, **kw) -> None:
        kw.setdefault("no_files", STUDY_OUT)
        add(f"toml-{tag}", [*base, "--problem", "p.toml"], cause=cause, iox=True,
            setup=write("p.toml", text), unchanged=("p.toml",), **kw)

    def sub(old: str, new: str, text: str = GOOD_TOML) -> str:
        assert old in text, old
        return text.replace(old, new, 1)

    t("unknown-top-key", "foo = 1\n" + GOOD_TOML, ("foo",))
    t("unknown-study-key", sub("budget = 4", "budgett = 4"), ("budgett",))
    t("unknown-section", GOOD_TOML + "[stuff]\na = 1\n", ("stuff",))
    t("budget-string", sub("budget = 4", 'budget = "ten"'), ("budget",))
    t("budget-float", sub("budget = 4", "budget = 4.5"), ("budget",))
    t("budget-1e12", sub("budget = 4", "budget = 1e12"), ("budget",))
    t("budget-1e12-integer", sub('sampler = "tplhd"\n', "").replace("budget = 4", "budget = 1000000000000"),
      ("budget",))
    t("budget-negative", sub("budget = 4", "budget = -4"), ("budget",))
    t("initial-1e8", sub("initial = 4", "initial = 1e8"), ("initial",))
    t("initial-1e8-integer", sub("initial = 4", "initial = 100000000").replace("budget = 4", "budget = 100000000"),
      ("initial", "budget"))
    t("seed-negative", GOOD_TOML + "seed = -1\n", ("seed",))
    t("seed-overflow", GOOD_TOML + f"seed = {U64_MAX}\n", ("seed",))
    t("K1-one-bound", sub("K1 = [0.5, 1.0]", "K1 = [0.5]"), ("K1",))
    t("K1-three-bounds", sub("K1 = [0.5, 1.0]", "K1 = [0.5, 0.7, 1.0]"), ("K1",))
    t("K1-inverted", sub("K1 = [0.5, 1.0]", "K1 = [1.0, 0.5]"), ("K1",))
    t("K1-equal", sub("K1 = [0.5, 1.0]", "K1 = [0.5, 0.5]"), ("K1",))
    t("K1-nan", sub("K1 = [0.5, 1.0]", "K1 = [nan, 1.0]"), ("K1",))
    t("K1-inf", sub("K1 = [0.5, 1.0]", "K1 = [0.5, inf]"), ("K1",))
    t("K1-strings", sub("K1 = [0.5, 1.0]", 'K1 = ["a", "b"]'), ("K1",))
    t("K1-scalar", sub("K1 = [0.5, 1.0]", "K1 = 0.5"), ("K1",))
    t("K1-table", sub("K1 = [0.5, 1.0]", "K1 = { lo = 0.5, hi = 1.0 }"), ("K1",))
    t("vary-unknown-param", sub("K1 = [0.5, 1.0]", "Foo = [0.5, 1.0]"), ("Foo",))
    t("fixed-unknown-param", sub("Omega = 0.6", "Bar = 0.6"), ("Bar",))
    t("fixed-string", sub("Omega = 0.6", 'Omega = "0.6"'), ("Omega",))
    t("fixed-nan", sub("Omega = 0.6", "Omega = nan"), ("Omega", "Ω"))
    t("fixed-Omega-zero", sub("Omega = 0.6", "Omega = 0.0"), ("Omega", "Ω"))
    t("fixed-K2-1e29", sub("Omega = 0.6", "Omega = 0.6\nK2 = 1e29").replace("K2 = [0.0, 0.6]\n", ""), ("K2",))
    t("fixed-K1-0-K2-negative", "qoi = \"sticking_time\"\n[vary]\nOmega = [0.5, 0.7]\n[fixed]\nK1 = 0.0\nK2 = -0.1\n"
      "[study]\nsampler = \"tplhd\"\nbudget = 2\ninitial = 2\n", ("K1", "K2", "restoring", "stiffness"))
    t("vary-K2-1e29", sub("K2 = [0.0, 0.6]", "K2 = [0.0, 1e29]"), ("K2",))
    t("vary-and-fixed", sub("Omega = 0.6", "Omega = 0.6\nK1 = 0.7"), ("K1",))
    t("vary-alias-twice", sub("K2 = [0.0, 0.6]", "K2 = [0.0, 0.6]\nmu_k = [0.1, 0.15]\n\"μk\" = [0.1, 0.15]"),
      ("mu_k", "μk"))
    t("fixed-alias-twice", sub("Omega = 0.6", "Omega = 0.6\n\"Ω\" = 0.7"), ("Omega", "Ω"))
    t("vary-z_max", sub("K2 = [0.0, 0.6]", "z_max = [0.001, 0.002]"), ("z_max",))
    t("vary-empty", sub("K1 = [0.5, 1.0]\nK2 = [0.0, 0.6]\n", ""), ("vary",))
    t("duplicate-key", sub("K2 = [0.0, 0.6]", "K2 = [0.0, 0.6]\nK1 = [0.5, 0.9]"), ("K1", "duplicate"))
    t("no-qoi", sub('qoi = "sticking_time"\n', ""), ("qoi",))
    t("qoi-bogus", sub('qoi = "sticking_time"', 'qoi = "chaos"'), ("qoi", "chaos"))
    t("preset-bogus", 'preset = "P9"\n', ("P9",))
    t("no-vary-section", 'qoi = "sticking_time"\n[study]\nbudget = 4\n', ("vary",))
    t("empty-file", "", ("qoi", "preset"))
    t("syntax-error", GOOD_TOML + "[study\n", ("p.toml", "TOML", "line", "parse"))
    t("binary", GARBAGE, ("p.toml", "UTF", "TOML"))
    t("non-utf8", GOOD_TOML.encode() + b"# \xff\n", ("p.toml", "UTF"))
    t("sampler-mivor-sticking", sub('sampler = "tplhd"', 'sampler = "mivor"'), ("mivor", "sampler", "sticking"))
    t("sampler-bogus", sub('sampler = "tplhd"', 'sampler = "bogus"'), ("bogus", "sampler"))
    t("stop_at-sticking", GOOD_TOML + "stop_at = 0.01\n", ("stop_at",))
    t("batch-zero", GOOD_TOML + "batch = 0\n", ("batch",))
    t("initial-one", sub("initial = 4", "initial = 1"), ("initial",))
    t("budget-below-initial", sub("budget = 4", "budget = 3"), ("budget",))
    t("workers-huge", GOOD_TOML + "workers = 100000\n", ("workers",))
    t("mode-bogus", GOOD_TOML + 'mode = "turbo"\n', ("mode", "turbo"))
    t("kernel-bogus", GOOD_TOML + 'kernel = "gauss"\n', ("kernel", "gauss"))
    t("crowding-bogus", GOOD_TOML + 'crowding = "x"\n', ("crowding",))
    t("nugget-bogus", GOOD_TOML + 'nugget = "x"\n', ("nugget",))
    t("fit_objective-bogus", GOOD_TOML + 'fit_objective = "x"\n', ("fit_objective",))
    t("reference_size-one", GOOD_TOML + "reference_size = 1\n", ("reference_size",))
    t("window-three", GOOD_TOML + "[evaluation]\nwindow = [150, 200, 250]\n", ("window",))
    t("window-one", GOOD_TOML + "[evaluation]\nwindow = [150]\n", ("window",))
    t("window-inverted", GOOD_TOML + "[evaluation]\nwindow = [250, 150]\n", ("window",))
    t("window-negative", GOOD_TOML + "[evaluation]\nwindow = [-10, 250]\n", ("window",))
    t("window-huge", GOOD_TOML + "[evaluation]\nwindow = [150, 1e300]\n", ("window",))
    t("rtol-negative", GOOD_TOML + "[evaluation]\nrtol = -1.0\n", ("rtol",))
    t("atol-nan", GOOD_TOML + "[evaluation]\natol = nan\n", ("atol",))
    t("threshold-zero", GOOD_TOML + "[evaluation]\nthreshold = 0.0\n", ("threshold",))
    t("lyapunov-on-sticking", GOOD_TOML + "[evaluation]\nt_average = 100.0\n", ("evaluation", "Lyapunov", "sticking"))
    t("lle_method-bogus", LLE_TOML + '[evaluation]\nlle_method = "magic"\n', ("lle_method", "magic"))
    t("lle_method-tangent", LLE_TOML + '[evaluation]\nlle_method = "tangent"\n', ("tangent", "Jacobian"))
    t("delta-zero", LLE_TOML + "[evaluation]\ndelta = 0.0\n", ("delta", "δ"))
    t("map_step-perturbation", LLE_TOML + "[evaluation]\nmap_step = 0.01\n", ("map_step",))
    t("t_average-huge", LLE_TOML + "[evaluation]\nt_average = 1e300\n", ("t_average",))
    t("t_transient-negative", LLE_TOML + "[evaluation]\nt_transient = -5.0\n", ("t_transient",))
    t("blocks-zero", LLE_TOML + "[evaluation]\nblocks = 0\n", ("blocks",))
    t("search-candidates-zero", GOOD_TOML + "[search]\ncandidates_per_dim = 0\n", ("candidates_per_dim",))
    t("search-starts-negative", GOOD_TOML + "[search]\nlocal_starts = -1\n", ("local_starts",))
    t("search-vertex-string", GOOD_TOML + '[search]\nvertex_seeds = "yes"\n', ("vertex_seeds",))
    t("search-unknown-key", GOOD_TOML + "[search]\ncandidates = 10\n", ("candidates",))
    # A name with path separators must not steer the default study directory elsewhere.
    add("toml-name-with-slash", [*RUN, "--problem", "p.toml"], cause=("name",), iox=True,
        setup=write("p.toml", 'name = "../outside"\n' + GOOD_TOML), no_files=("outside-tplhd-s1", "studies"))

    # Problem files given to the other commands.
    add("reference-toml-three-bounds", ["coordinator", "reference", "--problem", "p.toml", "--size", "4",
                                        "--cache", "cache", "--workers", "1", "--quiet"],
        cause=("K1",), iox=True, setup=write("p.toml", sub("K1 = [0.5, 1.0]", "K1 = [0.5, 0.7, 1.0]")),
        no_files=("cache",))
    add("compare-toml-window-three", ["coordinator", "compare", "--problem", "p.toml", "--sizes", "2", "-o", "cmp",
                                      "--cache", "cache", "--workers", "1", "--quiet"],
        cause=("window",), iox=True, setup=write("p.toml", GOOD_TOML + "[evaluation]\nwindow = [150, 200, 250]\n"),
        no_files=("cmp",))


def resume_cases() -> None:
    rs = ["coordinator", "resume", "study", "--workers", "1", "--quiet"]

    def rz(tag: str, cause, setup=None, expect="refuse", args=(), **kw) -> None:
        kw.setdefault("fixtures", ("study",))
        if expect == "refuse":
            kw.setdefault("unchanged", ("study/journal.jsonl",) if "journal-dir" not in tag else ())
        add(f"resume-{tag}", [*rs, *args], expect=expect, cause=cause, iox=True, setup=setup, **kw)

    def first_line(fn: Callable[[str], str]) -> Setup:
        return edit("study/journal.jsonl", lambda ls: [fn(ls[0]), *ls[1:]])

    rz("control", (), expect="accept")
    rz("torn-last-line-control", (), expect="accept",
       setup=lambda d: (d / "study/journal.jsonl").write_text(
           (d / "study/journal.jsonl").read_text().rstrip("\n")[:-5]))
    add("resume-dir-missing", ["coordinator", "resume", "nope", "--workers", "1", "--quiet"], cause=("nope",),
        iox=True, no_files=("nope",))
    add("resume-dir-is-file", ["coordinator", "resume", "afile", "--workers", "1", "--quiet"], cause=("afile",),
        iox=True, setup=files(afile="x"), unchanged=("afile",))
    add("resume-dir-empty-string", ["coordinator", "resume", "", "--workers", "1", "--quiet"],
        cause=("journal", "director", "path", "DIR"), iox=True)
    rz("journal-dir", (r"journal\.jsonl",), chain(remove("study/journal.jsonl"), mkdir("study/journal.jsonl")))
    rz("journal-missing", (r"journal",), remove("study/journal.jsonl"), unchanged=())
    rz("journal-empty", ("start", "empty", "journal"), files(study__journal_dot_jsonl=""), unchanged=())
    rz("journal-garbage-lines", ("start", "journal", "line", "JSON"),
       files(study__journal_dot_jsonl="hello\nworld\n{{{\n"))
    rz("journal-binary", ("journal",), write("study/journal.jsonl", GARBAGE))
    rz("format-2", ("format",), first_line(lambda l: l.replace('"format":1', '"format":2')))
    rz("format-string", ("format",), first_line(lambda l: l.replace('"format":1', '"format":"1"')))
    rz("format-huge", ("format",), first_line(lambda l: l.replace('"format":1', f'"format":{U64_MAX}')))
    rz("no-start-record", ("start",), edit("study/journal.jsonl", lambda ls: ls[1:]))
    rz("start-twice", ("start", "line", "record"), edit("study/journal.jsonl", lambda ls: [ls[0], *ls]))
    rz("garbage-in-middle", ("line", "journal", "record", "JSON"),
       edit("study/journal.jsonl", lambda ls: [*ls[:2], "not json at all", *ls[2:]]))
    rz("problem-missing", ("problem",),
       first_line(lambda l: re.sub(r'"problem":\{.*\},"reference"', '"reference"', l)))
    rz("problem-sampler-bogus", ("sampler", "bogus"),
       first_line(lambda l: l.replace('"sampler":"tplhd"', '"sampler":"bogus"')))
    rz("problem-budget-huge", ("budget",), first_line(lambda l: l.replace('"budget":4', '"budget":1000000000000')))
    rz("problem-bounds-inverted", ("K1", "vary", "bound"),
       first_line(lambda l: l.replace('["K1",0.5,1.0]', '["K1",1.0,0.5]')))
    rz("problem-Omega-nan", ("Omega", "problem"), first_line(lambda l: l.replace('"Omega":0.6', '"Omega":null')))
    rz("result-edited-coordinate", ("coordinat", "proposal", "point", "differ", "mismatch", r"\bx\b"),
       edit("study/journal.jsonl",
            lambda ls: [ls[0], ls[1], ls[2].replace('"x":[0.5,0.0]', '"x":[0.55,0.0]'), *ls[3:]]))
    rz("result-value-text", ("sticking_time", "result", "value"),
       edit("study/journal.jsonl",
            lambda ls: [*ls[:2], re.sub(r'"sticking_time":[^,]*', '"sticking_time":"bogus"', ls[2]), *ls[3:]]))
    rz("result-unknown-id", ("id", "99", "proposal"),
       edit("study/journal.jsonl", lambda ls: [*ls[:2], ls[2].replace('"id":0', '"id":99'), *ls[3:]]))
    rz("reference-tampered", ("reference",),
       first_line(lambda l: l.replace('"reference":null', '"reference":"/nonexistent/ref.csv"')),
       expect="either")
    rz("task-timeout=1e300", flag_cause("--task-timeout"), args=("--task-timeout", "1e300"))
    rz("workers=65", flag_cause("--workers"), args=("--workers", "65"))
    add("resume-dir-non-utf8", ["coordinator", "resume", b"st\xffudy", "--workers", "1", "--quiet"],
        expect="either", iox=True, fixtures=("study",), setup=rename_bytes("study", b"st\xffudy"))


def other_cases() -> None:
    good = files(good_dot_toml=GOOD_TOML)
    ref = ["coordinator", "reference", "--cache", "cache", "--workers", "1", "--quiet"]
    for tag, args, cause, nf in [
        ("problem=P9", ["--problem", "P9", "--size", "4"], ("P9",), ("cache",)),
        ("size=0", ["--problem", "good.toml", "--size", "0"], ("size",), ("cache",)),
        ("size=1", ["--problem", "good.toml", "--size", "1"], ("size",), ("cache",)),
        ("size=-1", ["--problem", "good.toml", "--size", "-1"], ("size",), ("cache",)),
        ("size=u64max", ["--problem", "good.toml", "--size", U64_MAX], ("size",), ("cache",)),
        ("lle-method-on-sticking", ["--problem", "good.toml", "--size", "4", "--lle-method", "paper"],
         ("lle.method", "sticking", "LLE"), ("cache",)),
        ("delta=-1", ["--problem", "P1", "--size", "4", "--delta", "-1"], ("delta", "δ"), ("cache",)),
        ("map-step=0", ["--problem", "P1", "--size", "4", "--map-step", "0"], ("map.step",), ("cache",)),
        ("task-timeout=1e300", ["--problem", "good.toml", "--size", "4", "--task-timeout", "1e300"],
         flag_cause("--task-timeout"), ("cache",)),
    ]:
        add(f"reference-{tag}", [*ref, *args], cause=cause, iox=True, setup=good, no_files=nf)
    add("reference-cache-file", ["coordinator", "reference", "--cache", "afile", "--workers", "1", "--quiet",
                                 "--problem", "good.toml", "--size", "4"], cause=("afile", "cache"), iox=True,
        setup=chain(good, files(afile="x")), unchanged=("afile",))
    add("reference-export-file", [*ref, "--problem", "good.toml", "--size", "4", "--export", "afile"],
        cause=("afile", "export"), iox=True, setup=chain(good, files(afile="x")), unchanged=("afile",))
    add("reference-cache-non-utf8", ["coordinator", "reference", "--cache", b"c\xff", "--workers", "1", "--quiet",
                                     "--problem", "good.toml", "--size", "4"], expect="either", iox=True,
        setup=good, no_files=(b"c\xff",))
    add("reference-control", [*ref, "--problem", "good.toml", "--size", "4"], expect="accept", iox=True, setup=good)

    cmp_ = ["coordinator", "compare", "-o", "cmp", "--cache", "cache", "--workers", "1", "--quiet"]
    for tag, args, cause in [
        ("problem-lle", ["--problem", "P1", "--sizes", "2"], ("sticking",)),
        ("problem=P9", ["--problem", "P9", "--sizes", "2"], ("P9",)),
        ("sizes=1", ["--sizes", "1"], ("sizes",)),
        ("sizes=0", ["--sizes", "0"], ("sizes",)),
        ("sizes=empty", ["--sizes", ""], ("sizes",)),
        ("sizes=negative", ["--sizes", "2,-1"], ("sizes",)),
        ("sizes=u64max", ["--sizes", U64_MAX], ("sizes",)),
        ("seed=-1", ["--sizes", "2", "--seed", "-1"], ("seed",)),
        ("task-timeout=1e300", ["--sizes", "2", "--task-timeout", "1e300"], flag_cause("--task-timeout")),
    ]:
        add(f"compare-{tag}", [*cmp_, *args], cause=cause, iox=True, no_files=("cmp",))
    add("compare-out-file", ["coordinator", "compare", "-o", "afile", "--sizes", "2", "--cache", "cache",
                             "--workers", "1", "--quiet"], cause=("afile",), iox=True,
        setup=files(afile="x"), unchanged=("afile",))
    add("compare-control", [*cmp_, "--sizes", "2"], expect="accept", iox=True)

    bc = ["coordinator", "bench-classify", "-o", "bench", "--cache", "cache", "--threads", "1"]
    small = ["--problems", "small-bump", "--samplers", "lhs", "--seeds", "1"]
    add("bench-control", [*bc, *small], expect="accept")
    for tag, args, cause in [
        ("seeds=0", ["--problems", "small-bump", "--samplers", "lhs", "--seeds", "0"], ("seeds",)),
        ("seeds=u64max", ["--problems", "small-bump", "--samplers", "lhs", "--seeds", U64_MAX], ("seeds",)),
        ("every=0", [*small, "--every", "0"], ("every",)),
        ("stop-at=0.7", [*small, "--stop-at", "0.7"], ("stop.at",)),
        ("stop-at=NaN", [*small, "--stop-at", "NaN"], ("stop.at",)),
        ("stop-at=-1", [*small, "--stop-at", "-1"], ("stop.at",)),
        ("problems=P0", ["--problems", "P0", "--samplers", "lhs", "--seeds", "1"], ("P0",)),
        ("problems=P9", ["--problems", "P9", "--samplers", "lhs", "--seeds", "1"], ("P9",)),
        ("problems=bogus", ["--problems", "bogus", "--samplers", "lhs", "--seeds", "1"], ("bogus",)),
        ("problems=empty", ["--problems", "", "--samplers", "lhs", "--seeds", "1"], ("problem",)),
        ("samplers=bogus", ["--problems", "small-bump", "--samplers", "bogus", "--seeds", "1"], ("bogus",)),
        ("samplers=empty", ["--problems", "small-bump", "--samplers", "", "--seeds", "1"], ("sampler",)),
        ("kernel=bogus", [*small, "--kernel", "bogus"], ("kernel", "bogus")),
        ("threads=0", [*small, "--threads", "0"], ("threads",)),
    ]:
        add(f"bench-{tag}", [*bc, *args], cause=cause, no_files=("bench",))
    add("bench-out-file", ["coordinator", "bench-classify", "-o", "afile", "--cache", "cache", "--threads", "1",
                           *small], cause=("afile",), setup=files(afile="x"), unchanged=("afile",))


def build_cases() -> list[Case]:
    worker_cases()
    design_cases()
    grid_cases()
    merge_cases()
    run_cases()
    resume_cases()
    other_cases()
    return CASES


# ---------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------


@dataclasses.dataclass
class Outcome:
    case: Case
    cmd: str
    rc: int | None
    seconds: float
    hung: bool
    panicked: bool
    stderr_first: str
    error_line: str  # the first line that says `error` or `panicked` (after any log lines)
    problems: list[str]  # failure kinds (empty: passed)
    details: list[str]


def quote(a: Arg) -> str:
    """Shell quoting, with $'..' for bytes that are not UTF-8."""
    if isinstance(a, bytes):
        try:
            a = a.decode()
        except UnicodeDecodeError:
            return "$'" + "".join(chr(b) if 32 <= b < 127 and b not in b"'\\" else f"\\x{b:02x}" for b in a) + "'"
    return shlex.quote(a)


class Runner:
    def __init__(self, bin_dir: Path, work: Path):
        self.bin_dir = bin_dir
        self.work = work
        self.fixture_dir = work / "fixtures"
        self.fixture_errors: dict[str, str] = {}
        self.counter = 0
        self.lock = threading.Lock()

    # --- environment and argv -----------------------------------------------------------

    def env(self, d: Path) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith(("STICKSLIP_", "RUST_LOG"))}
        env.update(TMPDIR=str(d), STICKSLIP_CACHE=str(d / "cache-env"), HOME=str(d / "home"),
                   XDG_CACHE_HOME=str(d / "home/.cache"), NO_COLOR="1", RUST_BACKTRACE="1")
        return env

    def argv(self, raw: list[Arg], d: Path, study: str, iox: bool) -> list[Arg]:
        """Program path, placeholders ({study}, {root}, {bin}), and the iceoryx2 isolation."""
        subst = {"{study}": study, "{root}": str(d / "iox"), "{bin}": str(self.bin_dir)}

        def sub(a: Arg) -> Arg:
            if isinstance(a, str):
                for k, v in subst.items():
                    a = a.replace(k, v)
            return a

        out = [sub(a) for a in raw]
        if out[0] in ("coordinator", "worker"):
            out[0] = str(self.bin_dir / out[0])
        if iox:
            out += ["--root", str(d / "iox"), "--study", study]
        return out

    def next_study(self) -> str:
        with self.lock:
            self.counter += 1
            return f"bi{os.getpid() % 100000}x{self.counter}"

    # --- fixtures -----------------------------------------------------------------------

    def make_fixtures(self, names: set[str]) -> None:
        """Runs the fixture commands once, sequentially (a few seconds)."""
        self.fixture_dir.mkdir(parents=True, exist_ok=True)
        (self.fixture_dir / "good.toml").write_text(GOOD_TOML)
        for name in sorted(names):
            outputs, raw = FIXTURES[name]
            argv = self.argv(raw, self.fixture_dir, self.next_study(), iox=True)
            try:
                p = subprocess.run(argv, cwd=self.fixture_dir, env=self.env(self.fixture_dir),
                                   stdin=subprocess.DEVNULL, capture_output=True, timeout=60,
                                   start_new_session=True)
                missing = [o for o in outputs if not (self.fixture_dir / o).exists()]
                if p.returncode != 0 or missing:
                    err = p.stderr.decode(errors="replace").strip().splitlines()
                    self.fixture_errors[name] = f"rc={p.returncode} missing={missing} {err[:1]}"
            except subprocess.TimeoutExpired:
                self.fixture_errors[name] = "timed out"

    def copy_fixture(self, name: str, d: Path) -> None:
        for o in FIXTURES[name][0]:
            src = self.fixture_dir / o
            if src.is_dir():
                shutil.copytree(src, d / o, ignore=shutil.ignore_patterns("lock", "*.lock"))
            else:
                shutil.copy2(src, d / o)

    # --- one case -----------------------------------------------------------------------

    def run(self, case: Case, index: int) -> Outcome:
        d = self.work / f"case-{index:04d}"
        d.mkdir(parents=True)
        study = self.next_study()
        argv = self.argv(case.argv, d, study, case.iox)
        cmd = " ".join(quote(a) for a in argv).replace(str(self.bin_dir) + "/", "")
        problems: list[str] = []
        details: list[str] = []
        for f in case.fixtures:
            if f in self.fixture_errors:
                return Outcome(case, cmd, None, 0.0, False, False, "", "", ["set-up"],
                               [f"fixture {f} failed: {self.fixture_errors[f]}"])
            self.copy_fixture(f, d)
        try:
            if case.setup:
                case.setup(d)
        except Exception as e:  # a broken case is reported, not hidden
            return Outcome(case, cmd, None, 0.0, False, False, "", "", ["set-up"], [f"set-up failed: {e!r}"])
        before = {f: digest(d / f) for f in case.unchanged}
        env = self.env(d)
        bg: list[subprocess.Popen] = []
        try:
            for raw, settle in case.background:
                bg.append(subprocess.Popen(self.argv(raw, d, study, False), cwd=d, env=env,
                                           stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                           stderr=open(d.parent / f"case-{index:04d}.bg{len(bg)}.err", "wb"),
                                           start_new_session=True))
                time.sleep(settle)
            if case.wait_for:
                deadline = time.monotonic() + 10
                while not (d / case.wait_for).exists() and time.monotonic() < deadline:
                    time.sleep(0.05)
            if case.late_setup:
                case.late_setup(d)
            rc, seconds, hung, err = run_group(argv, d, env, d.parent / f"case-{index:04d}")
        finally:
            for p in bg:
                kill_group(p)
        text = err.decode(errors="replace")
        lines = [l for l in text.splitlines() if l.strip()]
        first = lines[0].strip() if lines else ""
        error_line = next((l.strip() for l in lines if re.match(r"\s*error\b", l, re.I) or "panicked" in l), first)
        # Causes are looked for in the message, not in clap's usage line and tips.
        message = "\n".join(l for l in text.splitlines()
                            if not re.match(r"\s*(Usage:|tip:|For more information)", l))
        panicked = rc == 101 or "panicked" in text
        crashed = rc is not None and rc < 0 and not hung
        if hung:
            problems.append("hang")
        if panicked or crashed:
            problems.append("panic")
            if crashed:
                details.append(f"killed by signal {-rc}")
        refused = rc not in (0, None)
        if case.expect == "accept":
            if not hung and rc != 0:
                problems.append("refused-control")
        elif not hung:
            if case.expect == "refuse" and rc == 0:
                problems.append("accepted")
            if refused and not (panicked or crashed):
                if not text.strip():
                    problems.append("silent")
                elif case.cause and not any(re.search(c, message, re.I) for c in case.cause):
                    problems.append("cause-missing")
                    details.append(f"expected one of {list(case.cause)}")
                hits = [f for f in case.forbid if re.search(f, message, re.I)]
                if hits:
                    if "cause-missing" not in problems:
                        problems.append("cause-missing")
                    details.append(f"misleading: matched {hits}")
            if refused:
                left = [p for p in case.no_files if os.path.lexists(os.path.join(os.fsencode(d), os.fsencode(p)))]
                if left:
                    problems.append("files-left")
                    details.append("left: " + ", ".join(quote(p) for p in left))
                changed = [f for f, h in before.items() if digest(d / f) != h]
                if changed:
                    problems.append("files-changed")
                    details.append("changed: " + ", ".join(changed))
                if case.expect == "refuse" and seconds > SLOW_S and not problems:
                    problems.append("slow")
                    details.append(f"refused after {seconds:.1f} s")
        return Outcome(case, cmd, rc, seconds, hung, panicked or crashed, first, error_line, problems, details)


def digest(p: Path) -> str | None:
    try:
        return hashlib.sha256(p.read_bytes()).hexdigest()
    except OSError as e:
        return f"unreadable: {e.strerror}"


def run_group(argv: list[Arg], cwd: Path, env: dict[str, str], log: Path) -> tuple[int | None, float, bool, bytes]:
    """Runs argv in a new session (setsid: its own process group) with the timeout; the
    whole group is killed on timeout, and any process left in it afterwards (workers)."""
    out_path, err_path = log.with_suffix(".out"), log.with_suffix(".err")
    start = time.monotonic()
    hung = False
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        p = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                             start_new_session=True)
        try:
            rc: int | None = p.wait(timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            hung = True
            kill_group(p)
            rc = None
        else:
            kill_group(p, term_first=False)
    seconds = time.monotonic() - start
    with open(err_path, "rb") as f:
        text = f.read(1 << 20)
    return rc, seconds, hung, text


def kill_group(p: subprocess.Popen, term_first: bool = True) -> None:
    """Ends the process group this script started for `p` (its id is p.pid)."""
    try:
        if term_first and p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=2)
            except subprocess.TimeoutExpired:
                pass
        os.killpg(p.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    try:
        p.wait(timeout=5)
    except subprocess.TimeoutExpired:
        pass


# ---------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------

KIND_ORDER = ["panic", "hang", "accepted", "refused-control", "silent", "cause-missing", "files-left",
              "files-changed", "slow", "set-up"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin-dir", type=Path, default=REPO / "target" / "release")
    ap.add_argument("-k", dest="select", help="run only cases whose id contains SUBSTRING")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directories")
    ap.add_argument("--report", type=Path, help="write every outcome as JSON to this file")
    a = ap.parse_args()

    cases = build_cases()
    if a.select:
        cases = [c for c in cases if a.select in c.id]
    if a.list:
        for c in cases:
            print(f"{c.id:45} {c.expect:7} {' '.join(quote(x) for x in c.argv)}")
        print(f"{len(cases)} cases")
        return 0
    bin_dir = a.bin_dir.resolve()
    for b in ("coordinator", "worker"):
        if not os.access(bin_dir / b, os.X_OK):
            print(f"no executable {bin_dir / b}", file=sys.stderr)
            return 2

    # The `*-no-zenoh` cases expect the refusal of a build without the feature `zenoh`; a
    # build with it would listen or connect instead. A probe tells which build this is.
    probe = subprocess.run(
        [str(bin_dir / "worker"), "serve", "--study", "probe", "--connect", "tcp/127.0.0.1:1",
         "--token", "t", "--connect-timeout", "0"],
        capture_output=True, text=True, timeout=30, stdin=subprocess.DEVNULL,
    )
    if "feature" not in probe.stderr:
        skipped = [c for c in cases if c.id.endswith("no-zenoh")]
        cases = [c for c in cases if not c.id.endswith("no-zenoh")]
        print(f"(a build with the feature zenoh: {len(skipped)} cases for a build without it "
              f"skipped)")

    def stamp() -> list[float]:
        return [(bin_dir / b).stat().st_mtime for b in ("coordinator", "worker")]

    built = stamp()
    work = Path(tempfile.mkdtemp(prefix="bad-inputs-"))
    runner = Runner(bin_dir, work)
    started = time.monotonic()
    try:
        needed = {f for c in cases for f in c.fixtures}
        if needed:
            runner.make_fixtures(needed)
            for name, err in runner.fixture_errors.items():
                print(f"fixture {name} could not be made: {err}", file=sys.stderr)
        with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
            outcomes = list(pool.map(runner.run, cases, range(len(cases))))
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)

    failed = [o for o in outcomes if o.problems]
    for o in sorted(failed, key=lambda o: (min(KIND_ORDER.index(k) for k in o.problems), o.case.id)):
        rc = "timeout" if o.hung else o.rc
        extra = f" ({'; '.join(o.details)})" if o.details else ""
        err = f" | error: {o.error_line[:300]}" if o.error_line != o.stderr_first else ""
        print(f"FAIL {o.case.id} [{','.join(o.problems)}] rc={rc} {o.seconds:.1f}s{extra} $ {o.cmd}"
              f" | stderr: {o.stderr_first[:300]}{err}")
    if a.report:
        a.report.write_text(json.dumps([{
            "id": o.case.id, "expect": o.case.expect, "cmd": o.cmd, "rc": o.rc, "seconds": round(o.seconds, 2),
            "hung": o.hung, "panicked": o.panicked, "stderr_first": o.stderr_first, "error_line": o.error_line,
            "problems": o.problems,
            "details": o.details} for o in outcomes], indent=1, ensure_ascii=False))
    if stamp() != built:
        print("warning: the binaries were rebuilt during the sweep; outcomes may mix two builds")
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(max(built)))
    kept = f"kept: {work}" if a.keep else "removed"
    print(f"(binaries of {when}; {len(cases)} cases in {time.monotonic() - started:.0f} s; work dir {kept})")
    print(f"{len(outcomes) - len(failed)} passed, {len(failed)} failed")
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
