#!/usr/bin/env bash
# mesomix against LAMMPS's SDPD, side by side on this machine (issue #20).
#
# The reference fluid of MODEL §10 in both codes: LAMMPS's `pair_style sdpd/taitwater/isothermal`
# with `fix sph` (../shared/tools/in.sdpd_bench, built by ../shared/tools/build-lammps-sdpd) and
# `mesomix bench --cases flow` (the same lattice, mass, Tait EOS, η, T, Δt and support), whole
# processes timed from start to exit (set-up, list builds and all), alternating A B A B for
# `--pairs` pairs per point; prints each pair and the median ratio of wall times (LAMMPS / mesomix)
# per N and core count, and the 1 → 2-thread speed-up of mesomix. `flow+solute` (mesomix with the
# generic/binomial solute) is set against the same solute-free LAMMPS run.
#
# Usage: scripts/bench-vs-lammps.sh [--lammps LMP] [--n 1000,8000,64000] [--cores 1,2]
#                                   [--pairs 5] [--cases flow,flow+solute] [--lammps-skin 1.0]
# LMP defaults to what ../shared/tools/build-lammps-sdpd prints (it builds LAMMPS, ~8 min, once).
# Steps per point: 2000 at N ≤ 1000, 300 up to 8000, 40 beyond (override: --steps 2000,300,40).
# Nothing else should run on the machine meanwhile; the CPU model heads the output.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p mesomix
exec python3 scripts/bench_vs_lammps.py "$@"
