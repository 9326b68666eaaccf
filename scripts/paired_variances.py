#!/usr/bin/env python3
"""The difference of the region variances between two `validate multiscale-equilibrium` runs of
the same seeds, replica by replica.

Usage: python3 scripts/paired_variances.py A/multiscale_equilibrium.json B/multiscale_equilibrium.json

Two runs of the same seeds that differ only in how φ is advanced (`--solute-integrator split`
against `groot_warren`, or `--dt`) have the same motion, splits and merges — nothing that moves
the particles reads φ — and drive φ with the same noise, so their replicas' variances are
strongly correlated and the difference of the two runs is measured far more precisely than
either (docs/validation.md, "The time step's part, measured": correlation 0.999, σ of the
difference 0.01 % against 0.28 % for each run).

For every row (scheme, φ̄) present in both files, prints each region's variance / theory − 1 of
A and of B (mean over replicas ± its standard error from their scatter), the paired difference
A − B with its standard error (Student's t with n − 1 degrees of freedom gives the interval),
and the correlation of the replicas. Refuses files whose rows do not have the same seeds. Needs
the JSON's `variance_replicas` (written since 37760cb). Plain Python 3.
"""

import json
import math
import statistics
import sys


def rows(path):
    """The rows of one report, keyed by (scheme, φ̄)."""
    with open(path, encoding="utf-8") as f:
        report = json.load(f)
    out = {}
    for r in report["rows"]:
        if "variance_replicas" not in r:
            sys.exit(f"paired_variances: {path} has no variance_replicas (a run before 37760cb)")
        out[(r["scheme"], r["phi_bar"])] = r
    return report, out


def mean_se(xs):
    """Mean and standard error of the mean from the scatter."""
    return statistics.mean(xs), statistics.stdev(xs) / math.sqrt(len(xs))


def main(argv):
    if len(argv) != 3:
        sys.exit(__doc__.strip().split("\n\n")[1])
    (ra, a), (rb, b) = rows(argv[1]), rows(argv[2])
    print(
        f"A: {argv[1]} (solute integrator {ra.get('solute_integrator', 'split')})\n"
        f"B: {argv[2]} (solute integrator {rb.get('solute_integrator', 'split')})"
    )
    common = [k for k in a if k in b]
    if not common:
        sys.exit("paired_variances: the two files have no row (scheme, φ̄) in common")
    for key in common:
        x, y = a[key], b[key]
        if x["seeds"] != y["seeds"]:
            sys.exit(f"paired_variances: row {key} has different seeds in A and B; not paired")
        if len(x["seeds"]) < 2:
            sys.exit(f"paired_variances: row {key} has one replica; the scatter needs two")
        print(f"\n{key[0]} φ̄ = {key[1]} ({len(x['seeds'])} paired replicas)")
        for k, region in enumerate(("fine", "coarse")):
            theory = x[region]["variance_theory"]
            va = [v[k] / theory - 1.0 for v in x["variance_replicas"]]
            vb = [v[k] / theory - 1.0 for v in y["variance_replicas"]]
            d = [p - q for p, q in zip(va, vb)]
            (ma, sa), (mb, sb), (md, sd) = mean_se(va), mean_se(vb), mean_se(d)
            corr = statistics.correlation(va, vb) if len(va) > 2 else float("nan")
            print(
                f"  {region:6s} A {100 * ma:+.3f} % ± {100 * sa:.3f}   B {100 * mb:+.3f} % ± "
                f"{100 * sb:.3f}   A − B {100 * md:+.3f} % ± {100 * sd:.3f}   correlation {corr:.3f}"
            )


if __name__ == "__main__":
    main(sys.argv)
