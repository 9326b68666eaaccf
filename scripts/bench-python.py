"""The Python module's overhead against the CLI (issue #19), side by side on this machine.

    python scripts/bench-python.py [--steps 100000] [--pairs 3] [--particles 1000000]

1. Whole runs, alternating A B A B: `mesomix run examples/fixed_lattice.toml` (the CLI) and the
   same configuration through `mesomix.run(...)` in a fresh Python process (interpreter start,
   numpy import, the module, the outputs written — everything), `--steps` production steps, one
   thread each. Prints each pair's wall times and the median ratio Python / CLI.
2. Where the Python side's time goes, in one process (no machine noise in it): the seconds of
   `Simulation.run` over the same 10⁵ steps against the seconds inside the Rust stepping calls
   (what the GIL-released chunks took), and the import of the module.
3. Array access: a fixed lattice of about `--particles` particles; the time of reading each
   array (the first read of a state sorts the tags; later reads reuse the order) and of
   `set_phi`, median of 5 reads.

Needs the module installed (`pip install ./crates/python`) and target/release/mesomix built.
Prints the CPU model first.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(os.environ.get("MESOMIX_BIN", ROOT / "target" / "release" / "mesomix"))


def cpu_model() -> str:
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    return next((l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Model name")), "?")


def timed(args, **kw) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, **kw)
    return time.perf_counter() - t0


class _Timed:
    """The extension's simulation with its stepping calls timed (the seconds they return)."""

    def __init__(self, sim, log):
        self._sim, self._log = sim, log

    def advance(self, k):
        s = self._sim.advance(k)
        self._log.append(s)
        return s

    def __getattr__(self, name):
        return getattr(self._sim, name)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--particles", type=int, default=1000000)
    args = ap.parse_args()
    print(f"# CPU: {cpu_model()}; {os.cpu_count()} cores")
    cfg = ROOT / "examples" / "fixed_lattice.toml"
    sets = {"run.equilibration_steps": 0, "run.steps": args.steps}
    with tempfile.TemporaryDirectory() as tmp:
        cli = [str(BIN), "run", str(cfg), "--threads", "1", "-q", "--overwrite", "--out", f"{tmp}/cli"]
        for k, v in sets.items():
            cli += ["--set", f"{k}={v}"]
        py = [sys.executable, "-c",
              "import sys, mesomix; s = mesomix.run(sys.argv[1], sys.argv[2], "
              f"set={sets!r}, threads=1); print(s['trajectory_hash'])", str(cfg), f"{tmp}/py"]
        ratios = []
        for k in range(args.pairs):
            a = timed(cli)
            b = timed(py)
            ha = json.loads(Path(f"{tmp}/cli/summary.json").read_text())["trajectory_hash"]
            hb = json.loads(Path(f"{tmp}/py/summary.json").read_text())["trajectory_hash"]
            assert ha == hb, (ha, hb)
            ratios.append(b / a)
            print(f"pair {k + 1}: CLI {a:.2f} s, Python {b:.2f} s, Python / CLI {b / a:.4f} (hash {ha})")
        if ratios:
            print(f"median Python / CLI {statistics.median(ratios):.4f} over {len(ratios)} pairs "
                  f"({args.steps} steps of {cfg.name}, one thread)")

    t0 = time.perf_counter()
    import mesomix
    t_import = time.perf_counter() - t0
    bare = timed([sys.executable, "-c", "pass"])
    with_import = timed([sys.executable, "-c", "import mesomix"])
    print(f"# import mesomix (numpy included): {t_import:.3f} s in this process; a fresh "
          f"interpreter {bare:.3f} s, with the import {with_import:.3f} s")
    sim = mesomix.Simulation.from_file(cfg, set=sets, threads=1)
    inner = []
    advance = sim._sim.advance
    sim._sim = _Timed(sim._sim, inner)
    t0 = time.perf_counter()
    sim.run()
    total = time.perf_counter() - t0
    print(f"# Simulation.run over {args.steps} steps: {total:.3f} s, of which {sum(inner):.3f} s "
          f"in {len(inner)} stepping calls: Python's share {100 * (total - sum(inner)) / total:.3f} %")
    del advance

    n = round(args.particles ** (1 / 3))
    side = 3.125 * n  # the example's lattice spacing
    sim = mesomix.Simulation.from_file(
        cfg, threads=1,
        set={"box.lengths": [side] * 3, "lattice.0.hi": [side] * 3, "lattice.0.cells": [n] * 3,
             "run.equilibration_steps": 0, "run.steps": 10})
    sim.run(1)
    print(f"# arrays of {len(sim)} particles")
    for name in ("positions", "velocities", "phi", "mass", "h", "density", "tags", "kind"):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            getattr(sim, name)
            times.append(time.perf_counter() - t0)
        print(f"{name:10s}: first {1e3 * times[0]:7.1f} ms, median {1e3 * statistics.median(times):7.1f} ms")
    phi = sim.phi
    t0 = time.perf_counter()
    sim.set_phi(phi)
    print(f"set_phi   : {1e3 * (time.perf_counter() - t0):7.1f} ms")
    sim.run(1)
    t0 = time.perf_counter()
    sim.positions
    print(f"positions after a step (the tag order kept): {1e3 * (time.perf_counter() - t0):.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
