#!/usr/bin/env python3
"""Where a diffusion validation's steady slope deficit sits (issue #21): the steady profile's
deviation from the exact linear profile, split into a jump at each wall plane and a step at the
resolution interface.

    python3 scripts/steady_split.py DIR [DIR ...]

Each DIR is the output directory of `mesomix validate multiscale-diffusion` or `diffusion-walls`
(`--out DIR`); its JSON keeps every replica's steady-state bin sums (`raw`). Per replica, the
deviation d(z) = φ̄(z) − φ_exact(z) of the bins more than one support from both walls (and, with
an interface, more than one zone width from it) is fitted by a line on each side of the
interface (one line without one); each line is extrapolated to its wall plane (the jump there,
which a wall whose effective Dirichlet plane is shifted, or a boundary resistance, would give)
and to the interface (the step). All in % of Δφ = 0.2, pooled over the replicas of all DIRs:
mean ± standard error of the mean (replicas are independent). The whole-channel least-squares
slope / (Δφ/L) − 1, the validation's own number, is printed beside: with jumps j_lo, j_hi at the
walls and a step s at the mid-channel, a linear profile in between gives a slope deficit of
about −(j_hi − j_lo)/Δφ − s/(2Δφ). Plain Python 3, no packages.
"""

import json
import math
import os
import sys

DPHI = 0.2


def mean_se(xs):
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, float("nan")
    v = sum((x - m) ** 2 for x in xs) / (n - 1)
    return m, math.sqrt(v / n)


def fit(zs, ys):
    """Least-squares line through (zs, ys): (slope, intercept)."""
    n = len(zs)
    mz, my = sum(zs) / n, sum(ys) / n
    sxx = sum((z - mz) ** 2 for z in zs)
    b = sum((z - mz) * (y - my) for z, y in zip(zs, ys)) / sxx
    return b, my - b * mz


def load(d):
    for stem in ("multiscale_diffusion", "diffusion_walls"):
        p = os.path.join(d, stem + ".json")
        if os.path.exists(p):
            with open(p) as f:
                j = json.load(f)
            return stem, j
    sys.exit(f"{d}: no multiscale_diffusion.json or diffusion_walls.json")


def main(dirs):
    keys = ("j_lo", "j_hi", "step", "slope_fine", "slope_coarse", "slope", "centre_slope", "bias")
    rows = {k: [] for k in keys}
    for d in dirs:
        stem, j = load(d)
        rep = j.get("diffusion", j)
        raw = rep.get("raw") or j.get("raw")
        if not raw:
            sys.exit(f"{d}: the report holds no replica measurements (raw)")
        lower = rep.get("lower", 20.0)
        length = rep["length"]
        upper = lower + length
        steady = rep["steady"]
        centres = steady["z"] if "z" in steady else steady["centres"]
        multiscale = stem == "multiscale_diffusion"
        interface = 100.0 if multiscale else None
        support = 15.0 if multiscale or lower != 20.0 else 12.0
        zone = 9.0
        for r in raw:
            sums = r["steady"]
            dev = []
            for z, (s_phi, s_exact, n) in zip(centres, sums):
                if n > 0:
                    dev.append((z, (s_phi - s_exact) / n / DPHI * 100.0))
            inner = [(z, y) for z, y in dev if z - lower > support and upper - z > support]
            zs_all = [z for z, _ in dev]
            ys_all = [y for _, y in dev]
            # The slope of d over all bins: φ̄'s slope with the exact profile taken at the
            # particles' own positions.
            b_all, _ = fit(zs_all, ys_all)
            rows["slope"].append(b_all * length)
            # The validation's number: φ̄ per bin against the bin centres (the positions of the
            # particles within a bin are not the centre where the fluid layers against a wall);
            # their difference is that position bias, the exact profile's mean per bin against
            # its value at the centre.
            full = [(z, s_phi / n, s_exact / n) for z, (s_phi, s_exact, n) in zip(centres, sums) if n > 0]
            b_phi, _ = fit([z for z, _, _ in full], [p for _, p, _ in full])
            b_ex, _ = fit([z for z, _, _ in full], [e for _, _, e in full])
            rows["centre_slope"].append((b_phi / (DPHI / length) - 1.0) * 100.0)
            rows["bias"].append((b_ex / (DPHI / length) - 1.0) * 100.0)
            if interface is None:
                b, a = fit([z for z, _ in inner], [y for _, y in inner])
                rows["j_lo"].append(a + b * lower)
                rows["j_hi"].append(a + b * upper)
                rows["slope_fine"].append(b * length)
                continue
            fine = [(z, y) for z, y in inner if z < interface - zone]
            coarse = [(z, y) for z, y in inner if z > interface + zone]
            bf, af = fit([z for z, _ in fine], [y for _, y in fine])
            bc, ac = fit([z for z, _ in coarse], [y for _, y in coarse])
            rows["j_lo"].append(af + bf * lower)
            rows["j_hi"].append(ac + bc * upper)
            rows["step"].append((ac + bc * interface) - (af + bf * interface))
            rows["slope_fine"].append(bf * length)
            rows["slope_coarse"].append(bc * length)
    n = len(rows["slope"])
    print(f"{n} replicas from {len(dirs)} run(s); deviations in % of Δφ = {DPHI}")
    names = {
        "j_lo": "jump at the lower wall plane, d(lower)",
        "j_hi": "jump at the upper wall plane, d(upper)",
        "step": "step at the interface, d(100+) − d(100−)",
        "slope_fine": "slope of d, fine side (or whole), × L / Δφ",
        "slope_coarse": "slope of d, coarse side, × L / Δφ",
        "slope": "whole-channel fit of d: slope / (Δφ/L) − 1",
        "centre_slope": "the validation's: φ̄ at bin centres, slope/(Δφ/L) − 1",
        "bias": "of which the bins' positions: exact at centres",
    }
    for k, label in names.items():
        if rows[k]:
            m, se = mean_se(rows[k])
            print(f"  {label:<56} {m:+.3f} % ± {se:.3f}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
