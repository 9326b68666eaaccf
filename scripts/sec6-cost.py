#!/usr/bin/env python3
"""Where the Sec. VI set-up's cost per particle-step goes (issue #22): one feature at a time.

Builds a ladder of configurations from a periodic fluid to `examples/multiscale_sec6.toml`, each
adding one feature of the Sec. VI set-up (Δt = 0.05, the walls, the profile sampling, variable h,
the grad-h force, the coarse half with its interface), runs each with `mesomix run --threads 1`
for the same number of steps, in rounds (every variant once per round, so that a slow spell of
the machine touches all of them), and prints per variant the median particle-steps per second,
the pairs per particle and the list builds, as a Markdown table. Plain Python 3, no packages.

    python3 scripts/sec6-cost.py [--mesomix target/release/mesomix] [--steps 600] [--rounds 3]

Time it on an idle machine: nothing else running, and record `lscpu` with the numbers.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

FLUID = """version = 1
[box]
lengths = [{lx}, {lx}, 200.0]
periodic = [true, true, {pz}]
[fluid]
temperature = 1.0
diffusivity = 1.0
shear_viscosity = 1.9
bulk_viscosity = 0.9
[fluid.eos]
kind = "linear"
sound_speed = 5.0
density = 0.8
background_pressure = 0.0
[concentration]
scheme = "generic"
entropy = "binomial"
"""

SMOOTHING = """[smoothing]
variable = true
h0 = 1.2
grad_h = {grad_h}
"""

WALL = """[[lattice]]
kind = "wall"
wall_axis = "z"
wall_plane = {plane}
lo = [0.0, 0.0, {lo}]
hi = [{lx}, {lx}, {hi}]
cells = [{c}, {c}, 4]
mass = 100.0
phi = 0.4
"""

LATTICE = """[[lattice]]
lo = [0.0, 0.0, {lo}]
hi = [{lx}, {lx}, {hi}]
cells = [{c}, {c}, {cz}]
mass = 100.0
phi = 0.4
velocity = "thermal"
"""

EVENT = """[[event]]
at_time = {at}
set = {{ "lattice.2.phi" = 0.6 }}
"""

PROFILE = """[[profile]]
axis = "z"
bins = 40
window = 500.0
"""

RUN = """[run]
motion = "moving"
dt = {dt}
equilibration_steps = 0
steps = {steps}
sample_every = 20
seed = 1
"""


def one_resolution(steps, dt, walls, profile, smoothing, cross=50.0):
    """The one-resolution channel of Sec. VI (`examples/diffusion_walls.toml`, generic scheme,
    the upper wall's Dirichlet switch half way) or, without walls, the same box periodic and
    filled with fluid."""
    c = round(cross / 5.0)
    text = FLUID.format(lx=cross, pz="false" if walls else "true")
    if smoothing is not None:
        text += SMOOTHING.format(grad_h="true" if smoothing else "false")
    if walls:
        text += WALL.format(plane=20.0, lo=0.0, hi=20.0, lx=cross, c=c)
        text += LATTICE.format(lo=20.0, hi=180.0, lx=cross, c=c, cz=32)
        text += WALL.format(plane=180.0, lo=180.0, hi=200.0, lx=cross, c=c)
        text += EVENT.format(at=steps * dt / 2)
    else:
        text += LATTICE.format(lo=0.0, hi=200.0, lx=cross, c=c, cz=40)
    if profile:
        text += PROFILE
    return text + RUN.format(dt=dt, steps=steps)


def multiscale(root, steps, grad_h):
    """`examples/multiscale_sec6.toml` itself, run for `steps` steps from its start (the wall's
    Dirichlet switch half way)."""
    text = (root / "examples" / "multiscale_sec6.toml").read_text()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if key == "grad_h":
            line = f"grad_h = {'true' if grad_h else 'false'}"
        elif key == "equilibration_steps":
            line = "equilibration_steps = 0"
        elif key == "steps":
            line = f"steps = {steps}"
        elif key == "at_time":
            line = f"at_time = {steps * 0.05 / 2}"
        lines.append(line)
    return "\n".join(lines) + "\n"


def variants(root, steps):
    """(label, what it adds, config text), from the periodic fluid up to the Sec. VI box."""
    return [
        ("A", "periodic fluid 50×50×200, Δt = 0.01 (4000 particles)",
         one_resolution(steps, 0.01, False, False, None)),
        ("B", "A at Sec. VI's Δt = 0.05", one_resolution(steps, 0.05, False, False, None)),
        ("C", "B with the two walls (Dirichlet φ, 3200 fluid + 800 wall)",
         one_resolution(steps, 0.05, True, False, None)),
        ("C4", "C with a 4× cross-section, 100×100 (16 000 particles)",
         one_resolution(steps, 0.05, True, False, None, cross=100.0)),
        ("D", "C with the φ profile (40 bins, sampled every 20 steps)",
         one_resolution(steps, 0.05, True, True, None)),
        ("E", "D with variable h (grad-h off)", one_resolution(steps, 0.05, True, True, False)),
        ("F", "E with the grad-h force", one_resolution(steps, 0.05, True, True, True)),
        ("G", "multiscale_sec6 (coarse half, interface, split/merge), grad-h off",
         multiscale(root, steps, False)),
        ("H", "multiscale_sec6 as shipped", multiscale(root, steps, True)),
    ]


def run_one(mesomix, text, work, label, steps):
    cfg = work / f"{label}.toml"
    cfg.write_text(text)
    out = work / f"out-{label}"
    subprocess.run(
        [mesomix, "run", str(cfg), "--threads", "1", "--quiet", "--overwrite", "--out", str(out)],
        check=True, stdout=subprocess.DEVNULL,
    )
    s = json.loads((out / "summary.json").read_text())
    pairs = s["pair_updates_per_second"] / s["particle_steps_per_second"]
    return s["particle_steps_per_second"], pairs, s["list_builds"], s["particles"], s["trajectory_hash"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesomix", default="target/release/mesomix")
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--only", default="", help="comma-separated labels (default: all)")
    a = ap.parse_args()
    root = Path(__file__).resolve().parent.parent
    vs = variants(root, a.steps)
    if a.only:
        keep = set(a.only.split(","))
        vs = [v for v in vs if v[0] in keep]
    rates = {v[0]: [] for v in vs}
    info = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for r in range(a.rounds):
            for label, _, text in vs:
                rate, pairs, builds, n, h = run_one(a.mesomix, text, work, label, a.steps)
                rates[label].append(rate)
                if label in info and info[label][3] != h:
                    sys.exit(f"{label}: trajectory hash changed between rounds")
                info[label] = (pairs, builds, n, h)
                print(f"round {r + 1} {label}: {rate:.3e} p-steps/s", file=sys.stderr)
    base = statistics.median(rates[vs[0][0]])
    print(f"{a.steps} steps per run, {a.rounds} rounds, 1 thread; rate = median over rounds\n")
    print("| variant | adds | particles | pairs per particle | list builds | particle-steps/s "
          "(rounds) | cost per particle-step vs A |")
    print("|---|---|---|---|---|---|---|")
    for label, what, _ in vs:
        pairs, builds, n, _ = info[label]
        med = statistics.median(rates[label])
        each = ", ".join(f"{x:.3g}" for x in rates[label])
        print(f"| {label} | {what} | {n} | {pairs:.1f} | {builds} | {med:.3e} ({each}) | "
              f"{base / med:.2f}× |")


if __name__ == "__main__":
    main()
