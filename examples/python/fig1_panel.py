"""A quick panel of the paper's Fig. 1 from Python: the variance of φ on a fixed lattice against
Eq. (31), per scheme, particle mass and mean fraction, with the exact law of each scheme.

    pip install ./crates/python matplotlib
    python examples/python/fig1_panel.py [--out fig1_panel.png] [--threads 0]

It runs `mesomix.validate.fig1(quick=True)` (the 18 short cases of `mesomix validate fig1
--quick`, a few minutes on 2 cores) and plots, for each scheme, the measured deviation of the
variance from Eq. (31) with its error bar against φ̄, one colour per mass, beside the exact
law's prediction (lines), and prints each case with its verdict.
"""

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import mesomix  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="fig1_panel.png", help="the PNG to write")
    ap.add_argument("--threads", type=int, default=0, help="workers (0: every core)")
    args = ap.parse_args()

    rows = mesomix.validate.fig1(quick=True, threads=args.threads)
    schemes = sorted({(r["scheme"], r["entropy"]) for r in rows})
    fig, axes = plt.subplots(1, len(schemes), figsize=(4.2 * len(schemes), 3.6), sharey=True,
                             squeeze=False)
    for ax, (scheme, entropy) in zip(axes[0], schemes):
        mine = [r for r in rows if (r["scheme"], r["entropy"]) == (scheme, entropy)]
        for k, m in enumerate(sorted({r["mass"] for r in mine})):
            pts = sorted((r for r in mine if r["mass"] == m), key=lambda r: r["phi"])
            x = [r["phi"] + 0.01 * (k - 1) for r in pts]
            ax.errorbar(x, [100 * r["deviation"] for r in pts],
                        yerr=[100 * r["deviation_stderr"] for r in pts], fmt="o", capsize=3,
                        color=f"C{k}", label=f"m = {m:g}")
            ax.plot([r["phi"] for r in pts], [100 * r["reference"] for r in pts], "-",
                    color=f"C{k}", alpha=0.6)
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_title(f"{scheme} / {entropy}")
        ax.set_xlabel("mean fraction φ̄")
    axes[0][0].set_ylabel("variance deviation from Eq. (31) [%]")
    axes[0][0].legend(fontsize=8)
    fig.suptitle("Fig. 1, quick: points measured (±1σ), lines the reference each case is held to")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    failed = [r for r in rows if not r["pass"]]
    for r in rows:
        print(f"{r['scheme']}/{r['entropy']} m={r['mass']:g} φ̄={r['phi']}: "
              f"{100 * r['deviation']:+.2f} % ± {100 * r['deviation_stderr']:.2f} "
              f"(held to {100 * r['reference']:+.2f} % ± {100 * r['tolerance']:.2f}) "
              f"{'pass' if r['pass'] else 'FAIL'}")
    print(f"wrote {args.out}; {len(rows) - len(failed)} of {len(rows)} cases within tolerance")
    # (The quick cases are held to 2σ of their own sampling error: some fall outside by chance,
    # issue #22; the exit status is that of the run, not of the verdicts.)
    return 0


if __name__ == "__main__":
    sys.exit(main())
