#!/usr/bin/env python3
"""The seed table of issue #22: how the verdicts of `mesomix validate NAME --quick --seed S` fall
over independent seeds, and how well the runs' own error bars cover their deviations.

    python3 scripts/seed_table.py DIR [DIR ...]

Each DIR is the output directory of one validation run (`--out DIR`). For each it prints the
verdict (from the table's closing line), the number of checks passed / not resolved / failed,
and the coverage of the error bars: among the checks whose error comes from the run's own series
(τ_int errors; not the replica scatter, whose t-distribution has heavy tails at 2 replicas), the
fraction with |deviation| > 2σ (4.6 % if the σ are right and the deviations are noise) and the
largest |deviation|/σ; and, per validation run on several seeds, how much those checks scatter
between the runs against their reported σ (1 if the σ are right). Plain Python 3, no packages.
"""

import json
import os
import re
import sys

STEMS = [
    "multiscale_diffusion",
    "diffusion_walls",
    "fig1",
    "flow_equilibrium",
    "viscosity",
    "couette",
    "poiseuille",
    "multiscale_equilibrium",
    "structure_factor",
    "giant_fluctuations",
]


def verdict_line(md):
    for line in md.splitlines():
        if line.startswith("**Verdict:"):
            return line
    return ""


def counts_from_line(line):
    """Pass / not resolved / fail counts read off the verdict line, for a validation whose JSON
    does not record each check's verdict ("(3 checks", "1 of 3 checks not resolved", the failed
    checks' labels after FAIL)."""
    total = re.search(r"\((\d+) checks", line)
    n = int(total.group(1)) if total else 0
    unresolved = re.search(r"(\d+) of \d+ checks not resolved", line)
    u = int(unresolved.group(1)) if unresolved else 0
    f = 0
    if line.startswith("**Verdict: FAIL**") and "): " in line:
        # The failed checks' labels, "; "-separated, a repeated one as "label (×k)".
        for label in line.split("): ", 1)[1].rstrip(".").split("; "):
            k = re.search(r"\(×(\d+)\)$", label)
            f += int(k.group(1)) if k else 1
    return {"pass": max(n - u - f, 0), "unresolved": u, "fail": f}


def checks_of(stem, data):
    """(value, stderr, source, verdict) of every check the JSON records."""
    if stem == "multiscale_diffusion":
        data = data["diffusion"]
    if stem in ("multiscale_diffusion", "diffusion_walls"):
        return [(c["value"], c["stderr"], c["source"], c["verdict"]) for g in data["checks"] for c in g]
    if stem == "giant_fluctuations":
        return [(c["value"], c["stderr"], c["source"], c["verdict"]) for c in data["checks"]]
    if stem in ("couette", "poiseuille"):
        return [
            (c["value"], c["stderr"], c["source"], c["verdict"])
            for r in data["rows"]
            for g in r["checks"]
            for c in g
        ]
    if stem == "fig1":
        return [
            (r["deviation"] - r["reference"], r["deviation_stderr"], "series", r.get("verdict", ""))
            for r in data
        ]
    if stem == "flow_equilibrium":
        last = data["rows"][-1] if isinstance(data, dict) else data[-1]
        return [(t - 1.0, e, "series", "") for t, e in zip(last["temperature_xyz"], last["temperature_stderr"])]
    if stem == "viscosity":
        return [
            (r["error"], r["eta_measured_stderr"] / r["eta"], {"replicas": r["estimates"]}, r["verdict"])
            for r in data
        ]
    if stem == "multiscale_equilibrium":
        # Per row: T per bin against 1 (own errors, pooled over the replicas' series), the two
        # variances against the exact law and the fine − coarse offset (replica scatter). The
        # JSON keeps a verdict per kind, not per check: the counts come from the closing line.
        out = []
        for r in data["rows"]:
            reps = {"replicas": len(r["seeds"])}
            for t, e in r["temperature"]:
                out.append((t - 1.0, e, "series", ""))
            for part in ("fine", "coarse"):
                (v, e), th = r[part]["variance"], r[part]["variance_theory"]
                out.append((v / th - 1.0, e / th, reps, ""))
            out.append((r["offset"][0] - r["offset"][2], r["offset"][1], reps, ""))
        return out
    if stem == "structure_factor":
        # Per row of the fixed part: S(k) against its reference and Γ against the lattice
        # eigenvalue, each with its own error (the rows' family-wise tolerance decides "pass").
        out = []
        for r in data:
            if not r.get("judged", True):
                continue
            v = "pass" if r["pass"] else "fail"
            out.append((r["s"] / r["s_reference"] - 1.0, r["s_stderr"] / r["s_reference"], "series", v))
            out.append((r["gamma"] / r["gamma_lattice"] - 1.0, r["gamma_stderr"] / r["gamma_lattice"], "series", v))
        return out
    return []


def summarise(d):
    for stem in STEMS:
        jp = os.path.join(d, stem + ".json")
        if os.path.exists(jp):
            break
    else:
        return None
    with open(jp) as f:
        data = json.load(f)
    md_path = os.path.join(d, stem + ".md")
    md = open(md_path).read() if os.path.exists(md_path) else ""
    line = verdict_line(md)
    m = re.match(r"\*\*Verdict: ([^*]+)\*\*", line)
    verdict = m.group(1) if m else "?"
    checks = checks_of(stem, data)
    if not m and stem == "structure_factor":
        rows_failed = sum(1 for r in data if r.get("judged", True) and not r["pass"])
        verdict = "PASS" if rows_failed == 0 else f"FAIL ({rows_failed} rows)"
    counts = {v: sum(1 for c in checks if c[3] == v) for v in ("pass", "unresolved", "fail")}
    if checks and not any(counts.values()):
        counts = counts_from_line(line)
    zs = [abs(v) / e for v, e, s, _ in checks if s == "series" and e and e > 0]
    beyond = sum(1 for z in zs if z > 2.0)
    return {
        "dir": d,
        "series": [(v, e) for v, e, src, _ in checks if src == "series" and e and e > 0],
        "validation": stem,
        "verdict": verdict,
        "counts": counts,
        "series_checks": len(zs),
        "beyond_2sigma": beyond,
        "max_z": max(zs) if zs else float("nan"),
    }


def between_run_ratio(runs):
    """sqrt(Σ_c s_c² / Σ_c mean σ_c²) over the checks c that every run has (same count, same
    order): s_c the scatter of check c's value between the runs, σ_c its reported errors. None
    with fewer than 2 runs or differing check lists."""
    if len(runs) < 2 or len({len(r) for r in runs}) != 1 or not runs[0]:
        return None
    num = den = 0.0
    for c in range(len(runs[0])):
        vals = [r[c][0] for r in runs]
        mean = sum(vals) / len(vals)
        num += sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)
        den += sum(r[c][1] ** 2 for r in runs) / len(runs)
    return ((num / den) ** 0.5, len(runs[0]), len(runs))


def main(dirs):
    rows = [r for r in (summarise(d) for d in dirs) if r]
    print("| validation | run | verdict | checks pass / not resolved / fail | own-error checks beyond 2σ | largest \\|dev\\|/σ |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        c = r["counts"]
        share = f"{r['beyond_2sigma']} of {r['series_checks']}" if r["series_checks"] else "—"
        print(
            f"| {r['validation']} | {os.path.basename(r['dir'].rstrip('/'))} | {r['verdict']} | "
            f"{c['pass']} / {c['unresolved']} / {c['fail']} | {share} | {r['max_z']:.2f} |"
        )
    for stem in dict.fromkeys(r["validation"] for r in rows):
        ratio = between_run_ratio([r["series"] for r in rows if r["validation"] == stem])
        if ratio:
            print(
                f"\n{stem}: between the runs the own-error checks scatter {ratio[0]:.2f}× their "
                f"reported σ (pooled over {ratio[1]} checks × {ratio[2]} runs; 1 if the σ are right)."
            )
    total = sum(r["series_checks"] for r in rows)
    beyond = sum(r["beyond_2sigma"] for r in rows)
    if total:
        print(f"\nAll runs: {beyond} of {total} own-error checks beyond 2σ ({100.0 * beyond / total:.1f} %; 4.6 % expected for noise).")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
