"""The paper's Sec. VI channel from Python: diffusion between two Dirichlet walls after the upper
wall is switched from φ = 0.4 to 0.6, the profile φ(z) against the exact series (MODEL §9).

    pip install ./crates/python matplotlib
    python examples/python/channel_sec6.py [--quick] [--out channel_sec6.png] [--threads 0]

The set-up is examples/diffusion_walls.toml (walls z < 20 and z > 180, fluid between, m = 100),
read into a dict and changed from Python: fixed particles (the solute alone, minutes instead of
hours), the switch at t = 0, and 2000 time units after it (1000 with --quick) in profile windows
of 500. Each window's measured φ(z) (± its batch-means error) is plotted with the exact series
averaged over the same window,

    φ(z, t) = 0.4 + 0.2 ξ + (0.4/π) Σ_n ((−1)ⁿ/n) sin(nπξ) exp(−n²π² D_F t / L²),

ξ = (z − 20)/L, L = 160, D_F = D/ρ = 1.25. Prints each window's largest deviation in units of
the error bars and where it is. Those errors are the profile's batch means over one window
(20 batches of 25 time units), which miss the slowest fluctuation modes of the channel (decay
times up to 2075): read them as lower bounds. The verdict with errors from independent
replicas is `mesomix validate diffusion-walls` (docs/validation.md).
"""

import argparse
import math
import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import mesomix  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
L, Z0, DF = 160.0, 20.0, 1.25


def exact(z: np.ndarray, t: float, terms: int = 400) -> np.ndarray:
    """MODEL §9's series at time t after the switch."""
    xi = (z - Z0) / L
    n = np.arange(1, terms + 1)[:, None]
    s = ((-1.0) ** n / n * np.sin(n * math.pi * xi) * np.exp(-(n * math.pi / L) ** 2 * DF * t)).sum(0)
    return 0.4 + 0.2 * xi + 0.4 / math.pi * s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1000 time units instead of 2000")
    ap.add_argument("--out", default="channel_sec6.png", help="the PNG to write")
    ap.add_argument("--threads", type=int, default=0, help="threads (0: every core)")
    args = ap.parse_args()

    cfg = tomllib.loads((ROOT / "examples" / "diffusion_walls.toml").read_text())
    dt = cfg["run"]["dt"]
    t_end = 1000.0 if args.quick else 2000.0
    cfg["run"].update(motion="fixed", equilibration_steps=0, steps=int(round(t_end / dt)),
                      sample_every=20)
    for lattice in cfg["lattice"]:
        lattice.pop("velocity", None)          # fixed particles do not move
    cfg["event"][0]["at_time"] = 0.0           # the switch before the first step
    cfg["profile"][0]["window"] = 500.0

    sim = mesomix.Simulation.from_dict(cfg, threads=args.threads)

    def progress(s: mesomix.Simulation) -> None:
        print(f"  t = {s.time:7.1f} of {t_end:g}", file=sys.stderr)

    sim.run(callback=progress, every=max(1, sim.total_steps // 10))
    sim.finish()

    windows = sim.profiles[0]["windows"]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    worst = 0.0
    for k, w in enumerate(windows):
        z, phi, err = w["x"], w["phi"], w["phi_stderr"]
        inside = (z > Z0) & (z < Z0 + L) & np.isfinite(phi)
        # The exact profile averaged over the window's sample times.
        ts = np.arange(w["start"], w["end"], dt * cfg["run"]["sample_every"]) + dt * cfg["run"]["sample_every"]
        ref = np.mean([exact(z[inside], t) for t in ts], axis=0)
        dev = np.abs(phi[inside] - ref) / err[inside]
        at = float(z[inside][int(np.nanargmax(dev))])
        worst = max(worst, float(np.nanmax(dev)))
        ax.errorbar(z[inside], phi[inside], yerr=err[inside], fmt="o", ms=3, color=f"C{k}",
                    label=f"t = {w['start']:g}–{w['end']:g}")
        zz = np.linspace(Z0, Z0 + L, 200)
        ax.plot(zz, np.mean([exact(zz, t) for t in ts[:: max(1, len(ts) // 50)]], axis=0),
                color=f"C{k}", lw=1)
        print(f"window {w['index']} (t = {w['start']:g}..{w['end']:g}, {w['samples']} samples): "
              f"largest |φ − exact| = {np.nanmax(dev):.2f} σ (batch means) at z = {at:g}, "
              f"of {inside.sum()} bins; rms {np.sqrt(np.nanmean(dev ** 2)):.2f} σ")
    ax.plot([Z0, Z0 + L], [0.4, 0.6], "k--", lw=0.8, label="steady state")
    ax.set_xlabel("z")
    ax.set_ylabel("φ")
    ax.set_title("Sec. VI channel (fixed particles): measured (points) and exact (lines)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}; largest deviation {worst:.2f} σ of the batch-means errors")
    return 0


if __name__ == "__main__":
    sys.exit(main())
