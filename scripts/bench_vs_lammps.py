"""The loop of scripts/bench-vs-lammps.sh (read its header): mesomix and LAMMPS alternating.

Plain Python 3, no packages. Each timed run is a whole process (`time.perf_counter` around it).
"""

import argparse
import os
import re
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MESOMIX = os.path.join(ROOT, "target", "release", "mesomix")
INPUT = os.path.join(ROOT, "..", "shared", "tools", "in.sdpd_bench")
BUILDER = os.path.join(ROOT, "..", "shared", "tools", "build-lammps-sdpd")
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}


def cube_side(n):
    side = round(n ** (1 / 3))
    if side**3 != n:
        sys.exit(f"--n {n}: not a cube (the lattice has side³ particles); try {side**3}")
    return side


def default_steps(n):
    return 2000 if n <= 1000 else 300 if n <= 8000 else 40


def timed(cmd, env=None):
    """Wall time of one whole process; its output, for the checks."""
    t0 = time.perf_counter()
    out = subprocess.run(
        cmd, env={**os.environ, **(env or {})}, capture_output=True, text=True
    )
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        sys.exit(f"failed ({out.returncode}): {' '.join(cmd)}\n{out.stdout}\n{out.stderr}")
    return dt, out.stdout


def mesomix(case, n, threads, steps):
    cmd = [MESOMIX, "bench", "--cases", case, "--n", str(n), "--threads", str(threads),
           "--steps", str(steps), "--seconds", "0", "--warmup", "0"]
    dt, out = timed(cmd)
    row = [r for r in out.splitlines() if r.startswith(f"| {case} |")]
    if not row:
        sys.exit(f"mesomix bench printed no row for {case}:\n{out}")
    return dt


def lammps(lmp, n, ranks, steps, skin):
    cmd = ["mpirun", "--oversubscribe", "-np", str(ranks), lmp, "-in", INPUT,
           "-var", "n", str(cube_side(n)), "-var", "nsteps", str(steps),
           "-var", "skin", str(skin), "-log", "none"]
    dt, out = timed(cmd, MPI_ENV)
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", out)
    if not m or int(m.group(3)) != steps or int(m.group(4)) != n:
        sys.exit(f"LAMMPS did not run {steps} steps of {n} atoms:\n{out[-2000:]}")
    return dt


def cpu_model():
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        m = re.search(r"Model name:\s*(.+)", out)
        cores = re.search(r"^CPU\(s\):\s*(\d+)", out, re.M)
        return f"{m.group(1).strip() if m else '?'}, {cores.group(1) if cores else '?'} CPUs"
    except OSError:
        return "unknown (no lscpu)"


def main():
    ap = argparse.ArgumentParser(description="mesomix against LAMMPS SDPD, side by side")
    ap.add_argument("--lammps", help="the lmp_mpi binary (default: build-lammps-sdpd's)")
    ap.add_argument("--n", default="1000,8000,64000", help="particle numbers (cubes)")
    ap.add_argument("--cores", default="1,2", help="mesomix threads = LAMMPS ranks")
    ap.add_argument("--pairs", type=int, default=5, help="A B pairs per point")
    ap.add_argument("--cases", default="flow,flow+solute", help="mesomix bench cases")
    ap.add_argument("--steps", help="steps per N, comma separated (default 2000/300/40)")
    ap.add_argument("--lammps-skin", type=float, default=1.0,
                    help="LAMMPS's neighbour skin (in.sdpd_bench's default 1.0)")
    a = ap.parse_args()
    sizes = [int(x) for x in a.n.split(",")]
    for n in sizes:
        cube_side(n)
    cores = [int(x) for x in a.cores.split(",")]
    cases = a.cases.split(",")
    steps = [int(x) for x in a.steps.split(",")] if a.steps else [default_steps(n) for n in sizes]
    if len(steps) != len(sizes):
        sys.exit(f"--steps has {len(steps)} values for {len(sizes)} sizes in --n")
    if a.pairs < 1:
        sys.exit("--pairs must be at least 1")
    lmp = a.lammps or subprocess.run([BUILDER], capture_output=True, text=True,
                                     check=True).stdout.strip().splitlines()[-1]
    if not os.access(lmp, os.X_OK):
        sys.exit(f"--lammps {lmp}: not an executable")
    print(f"# CPU: {cpu_model()}; load average before: {os.getloadavg()[0]:.2f}")
    print(f"# mesomix `bench` (skin 0.2) against LAMMPS in.sdpd_bench (skin {a.lammps_skin}), "
          f"whole-process wall times, {a.pairs} alternating pairs per point")
    summary = []
    for n, st in zip(sizes, steps):
        for case in cases:
            one_thread = {}
            for c in cores:
                ratios, ms, ls = [], [], []
                for k in range(a.pairs):
                    tm = mesomix(case, n, c, st)
                    tl = lammps(lmp, n, c, st, a.lammps_skin)
                    ms.append(tm)
                    ls.append(tl)
                    ratios.append(tl / tm)
                    print(f"N {n:>6} {case:<12} {c} core(s), {st} steps, pair {k + 1}: "
                          f"mesomix {tm:7.2f} s, LAMMPS {tl:7.2f} s, ratio {tl / tm:5.2f}",
                          flush=True)
                one_thread[c] = ms
                row = [n, case, c, st, statistics.median(ms), statistics.median(ls),
                       statistics.median(ratios), min(ratios), max(ratios)]
                if c != cores[0] and cores[0] == 1:
                    sp = [o / m for o, m in zip(one_thread[1], ms)]
                    row.append(f"{statistics.median(sp):.2f}× ({min(sp):.2f}–{max(sp):.2f})")
                else:
                    row.append("")
                summary.append(row)
    print()
    print("| N | case | cores | steps | mesomix (median) | LAMMPS (median) "
          "| LAMMPS / mesomix, median (range) | mesomix 1 → c threads |")
    print("|---|---|---|---|---|---|---|---|")
    for n, case, c, st, tm, tl, r, lo, hi, sp in summary:
        print(f"| {n} | `{case}` | {c} | {st} | {tm:.2f} s | {tl:.2f} s "
              f"| **{r:.2f}×** ({lo:.2f}–{hi:.2f}) | {sp} |")


if __name__ == "__main__":
    main()
