#!/usr/bin/env python3
"""The mean φ offset between two mass groups, from antithetic pairs of `mesomix run`.

Usage: python3 scripts/antithetic_offset.py [--zones A,B,C,D] RUN_DIR PARTNER_DIR [RUN_DIR PARTNER_DIR ...]

--zones A,B,C,D adds the offset between two slabs of the runs' z profiles (`[[profile]] axis =
"z"`, every window): the count-weighted mean φ of the bins with centres in (A, B) minus that of
(C, D) — e.g. 10,50,60,100 for the fine and coarse bulk of examples/multiscale_sec5.toml.

Each pair is one run and its partner with `concentration.antithetic = true` (every solute noise
increment's sign flipped, the momentum noise untouched). Where nothing that moves the particles
reads φ, the two runs have the same positions, velocities, splits and merges (checked here on
the summaries: kinetic temperature, pressure, splits, merges, final momentum must agree bit for
bit), and the noise enters φ − φ̄ with opposite signs: the pair's average of a φ statistic keeps
its expectation and loses the first-order noise. For the `paper` scheme E[φ_i] = φ̄ exactly
(linear drift, zero-mean noise; docs/validation.md, "Which fine − coarse offset to expect"), so
the average over pairs of the offset ⟨φ⟩_light − ⟨φ⟩_heavy is a low-variance test of it.

Prints, per pair, the offset of each run and of their average; then the mean over the runs taken
alone and over the pairs, each with its standard error from the scatter (Student's t with
n − 1 degrees of freedom; the pairs are independent when their seeds differ). Plain Python 3.
"""

import csv
import json
import math
import statistics
import sys
from pathlib import Path

SAME_MOTION_KEYS = ["kinetic_temperature", "pressure_mean", "splits", "merges", "momentum_final"]


def offset(summary):
    """⟨φ⟩ of the lightest group minus that of the heaviest, and the two masses."""
    groups = sorted(summary["groups"], key=lambda g: g["mass"])
    if len(groups) < 2:
        sys.exit("antithetic_offset: a summary with fewer than two mass groups")
    return groups[0]["phi_mean"] - groups[-1]["phi_mean"], groups[0]["mass"], groups[-1]["mass"]


def exact_offset(summary):
    """The same offset in the exact stationary law exp(S(φ) + λNφ) of the summary's entropy
    (`phi_mean_exact`): the theory of the `generic` scheme; `paper`'s is 0."""
    groups = sorted(summary["groups"], key=lambda g: g["mass"])
    return groups[0]["phi_mean_exact"] - groups[-1]["phi_mean_exact"]


def load(d):
    path = Path(d) / "summary.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        sys.exit(f"antithetic_offset: cannot read {path}: {e}")


def zone_offset(d, zones):
    """Count-weighted mean φ of the z-profile bins with centres in (A, B) minus that in (C, D)."""
    a, b, c, e = zones
    sums = [[0.0, 0.0], [0.0, 0.0]]
    files = [p for p in sorted((Path(d) / "profiles").glob("z_*.csv")) if "by_mass" not in p.name]
    if not files:
        sys.exit(f"antithetic_offset: --zones needs the z profiles of {d} (profiles/z_*.csv)")
    for p in files:
        rows = csv.DictReader(line for line in p.read_text().splitlines() if not line.startswith("#"))
        for row in rows:
            x, n, phi = float(row["x"]), float(row["count"]), float(row["phi"])
            for k, (lo, hi) in enumerate([(a, b), (c, e)]):
                if lo < x < hi:
                    sums[k][0] += n * phi
                    sums[k][1] += n
    if sums[0][1] == 0 or sums[1][1] == 0:
        sys.exit(f"antithetic_offset: no profile bin of {d} lies inside --zones {zones}")
    return sums[0][0] / sums[0][1] - sums[1][0] / sums[1][1]


def antithetic(d):
    """Whether the run in `d` had `concentration.antithetic = true` (its resolved configuration)."""
    try:
        text = (Path(d) / "config.resolved.toml").read_text()
    except OSError:
        return None
    return any(line.split("#")[0].replace(" ", "") == "antithetic=true" for line in text.splitlines())


def mean_and_error(xs):
    m = statistics.fmean(xs)
    e = statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else float("nan")
    return m, e


def main(argv):
    zones = None
    if argv[:1] == ["--zones"] and len(argv) > 1:
        try:
            zones = [float(x) for x in argv[1].split(",")]
        except ValueError:
            zones = []
        if len(zones) != 4:
            sys.exit(f"antithetic_offset: --zones takes four numbers A,B,C,D, not {argv[1]!r}")
        argv = argv[2:]
    if len(argv) < 2 or len(argv) % 2:
        sys.exit(__doc__)
    alone, pairs, zone_pairs = [], [], []
    extra = " slabs: run, partner, pair average |" if zones else ""
    print("| pair | seed | offset (run) | offset (partner) | pair average | same motion |" + extra)
    print("|---|---|---|---|---|---|" + ("---|" if zones else ""))
    for k in range(0, len(argv), 2):
        a, b = load(argv[k]), load(argv[k + 1])
        if antithetic(argv[k]) is not False or antithetic(argv[k + 1]) is not True:
            sys.exit(f"antithetic_offset: {argv[k]} must be a run and {argv[k + 1]} its partner "
                     "with concentration.antithetic = true (their config.resolved.toml say otherwise)")
        (oa, m1, m2), (ob, _, _) = offset(a), offset(b)
        same = all(a.get(key) == b.get(key) for key in SAME_MOTION_KEYS)
        alone += [oa, ob]
        pairs.append(0.5 * (oa + ob))
        cols = ""
        if zones:
            za, zb = zone_offset(argv[k], zones), zone_offset(argv[k + 1], zones)
            zone_pairs.append(0.5 * (za + zb))
            cols = f" {za:+.6f}, {zb:+.6f}, {zone_pairs[-1]:+.7f} |"
        print(
            f"| {k // 2 + 1} | {a.get('seed')} | {oa:+.6f} | {ob:+.6f} | {pairs[-1]:+.7f} | "
            f"{'yes' if same else '**no**'} |{cols}"
        )
    m, e = mean_and_error(alone)
    print(f"\noffset ⟨φ⟩(m = {m1:g}) − ⟨φ⟩(m = {m2:g}):")
    print(f"  runs alone ({len(alone)}): {m:+.6f} ± {e:.6f}")
    theory = 0.0 if a.get("scheme") == "paper" else exact_offset(a)
    why = "paper: E[φ_i] = φ̄ exactly" if a.get("scheme") == "paper" else "the exact law of its entropy"
    print(f"  theory ({why}): {theory:+.6f}")
    for label, xs in [("pair averages", pairs)] + ([("slabs, pair averages", zone_pairs)] if zones else []):
        m, e = mean_and_error(xs)
        print(f"  {label} ({len(xs)}): {m:+.7f} ± {e:.7f}  (t = {m / e:+.2f} on {len(xs) - 1})"
              if len(xs) > 1 else f"  {label}: {m:+.7f}")


if __name__ == "__main__":
    main(sys.argv[1:])
