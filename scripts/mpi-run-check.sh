#!/usr/bin/env bash
# `mpirun -n R mesomix run` against the one-process run (issue #18): for R in RANKS, for the
# reference fluid (with and without solute near φ = 0), the walled channel with a Dirichlet switch
# and reflected crossings, the Sec. V multiscale box (variable h, splits and merges) and fixed
# particles of two masses, every output file is byte-identical — thermo log, histograms, profiles, plots, XYZ and VTK frames, and
# summary.json apart from its timing keys and `ranks`; a checkpoint written on 3 ranks continues
# on 2 ranks and in one process into the uninterrupted run (the reference fluid and the multiscale
# box); mass, momentum and solute are conserved to 1e-12 (relative) over --long steps of the
# multiscale box on 4 ranks.
#
#   scripts/mpi-run-check.sh [--ranks "2 3 4"] [--long 10000] [--out DIR] [--features mpi]
#
# Needs OpenMPI (Debian: libopenmpi-dev openmpi-bin libclang-dev) and plain python3. As root,
# OpenMPI wants OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 (set here).
set -euo pipefail
cd "$(dirname "$0")/.."
RANKS="2 3 4"
LONG=10000
OUT=target/mpi-run-check
FEATURES=mpi
while [ $# -gt 0 ]; do
    case "$1" in
        --ranks) RANKS="$2"; shift 2 ;;
        --long) LONG="$2"; shift 2 ;;
        --out) OUT="$2"; shift 2 ;;
        --features) FEATURES="$2"; shift 2 ;;
        *) echo "unknown option $1 (see the header of $0)" >&2; exit 2 ;;
    esac
done
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cargo build --release -q -p mesomix --features "$FEATURES"
BIN=target/release/mesomix
MPIRUN=(mpirun --oversubscribe -n)
rm -rf "$OUT" && mkdir -p "$OUT"

# same DIR_A DIR_B: every file equal, summary.json apart from timing keys and `ranks`.
same() {
    python3 - "$1" "$2" <<'PY'
import json, os, sys
a, b = sys.argv[1:3]
skip = {"log.txt", "checkpoint.mmx"}
loose = {"ranks", "threads", "wall_seconds", "particle_steps_per_second", "pair_updates_per_second"}
files = lambda d: sorted(os.path.relpath(os.path.join(r, f), d) for r, _, fs in os.walk(d) for f in fs)
fa, fb = files(a), files(b)
if fa != fb:
    sys.exit(f"{a} vs {b}: different files: {sorted(set(fa) ^ set(fb))}")
n = 0
for f in fa:
    if f in skip:
        continue
    x, y = (open(os.path.join(d, f), "rb").read() for d in (a, b))
    if f == "summary.json":
        x, y = ({k: v for k, v in json.loads(t).items() if k not in loose} for t in (x, y))
    if x != y:
        sys.exit(f"{a} vs {b}: {f} differs")
    n += 1
print(f"  {b}: {n} files identical to {a}'s")
PY
}

run_case() {
    local name="$1" file="$2"; shift 2
    echo "== $name: one process, then mpirun -n R for R in $RANKS"
    "$BIN" run "$file" --out "$OUT/$name-1" --threads 1 -q "$@"
    for r in $RANKS; do
        # (Two worker threads per rank on 2 ranks, one otherwise.)
        local t=1; [ "$r" = 2 ] && t=2
        "${MPIRUN[@]}" "$r" "$BIN" run "$file" --out "$OUT/$name-$r" --threads "$t" -q "$@"
        same "$OUT/$name-1" "$OUT/$name-$r"
    done
}

FLOW=(--set run.dt=0.05 --set run.equilibration_steps=40 --set run.steps=160
      --set output.xyz_every=50 --set output.vtk_every=100
      --set profile.0.axis=z --set profile.0.bins=5)
run_case flow examples/flow_case2.toml "${FLOW[@]}"
run_case flow-dilute examples/flow_case2.toml "${FLOW[@]}" --set lattice.0.phi=0.01
# The Sec. VI channel: walls, the upper wall's Dirichlet switch (an event), hot and without the
# wall repulsion so that particles cross the planes and are reflected.
run_case walls examples/diffusion_walls.toml --set run.equilibration_steps=40 --set run.steps=100 \
    --set event.0.at_time=4.0 --set walls.repulsion_energy=0 --set fluid.temperature=20 \
    --set output.xyz_every=50
python3 -c "import json,sys; c=json.load(open('$OUT/walls-1/summary.json'))['wall_crossings']; print(f'  walls: {c} crossings reflected'); sys.exit(c == 0)"
# The Sec. V multiscale box: variable h with grad-h, splits and merges from the first steps on
# (at subdomain boundaries: the interfaces lie near the faces of the subdomains).
run_case multiscale examples/multiscale_sec5.toml --set run.equilibration_steps=20 \
    --set run.steps=130 --set output.xyz_every=50
python3 -c "import json; s=json.load(open('$OUT/multiscale-1/summary.json')); print(f\"  multiscale: {s['splits']} splits, {s['merges']} merges\")"
run_case fixed examples/checkerboard.toml --set run.equilibration_steps=30 --set run.steps=300 \
    --set output.xyz_every=100 --set profile.0.axis=x --set profile.0.bins=4

echo "== a checkpoint written on 3 ranks, continued on 2 ranks and in one process"
restart_case() {
    local name="$1" file="$2" first="$3" total="$4"; shift 4
    "$BIN" run "$file" --out "$OUT/restart-$name-full" --threads 1 -q "$@" --set run.steps="$total"
    "${MPIRUN[@]}" 3 "$BIN" run "$file" --out "$OUT/restart-$name-part" --threads 1 -q "$@" \
        --set run.steps="$first"
    for r in 2 1; do
        if [ "$r" = 1 ]; then launch=(); else launch=("${MPIRUN[@]}" "$r"); fi
        "${launch[@]}" "$BIN" run "$file" --out "$OUT/restart-$name-on-$r" --threads 1 -q "$@" \
            --set run.steps="$total" --restart "$OUT/restart-$name-part/checkpoint.mmx"
        python3 - "$OUT/restart-$name-full" "$OUT/restart-$name-on-$r" <<'PY'
import json, sys
a, b = (json.load(open(f"{d}/summary.json")) for d in sys.argv[1:3])
for k in ["trajectory_hash", "groups", "kinetic_temperature", "pressure_mean", "momentum_final",
          "solute_final", "splits", "merges"]:
    if a[k] != b[k]:
        sys.exit(f"{sys.argv[2]}: {k} differs from the uninterrupted run: {a[k]} vs {b[k]}")
if open(f"{sys.argv[1]}/thermo.csv").read() != open(f"{sys.argv[2]}/thermo.csv").read():
    sys.exit(f"{sys.argv[2]}: thermo.csv differs from the uninterrupted run")
print(f"  {sys.argv[2]}: hash {b['trajectory_hash']}, statistics and thermo log as uninterrupted")
PY
    done
}
restart_case flow examples/flow_case2.toml 60 160 --set run.dt=0.05 \
    --set run.equilibration_steps=40 --set output.xyz_every=50
restart_case multiscale examples/multiscale_sec5.toml 70 200 --set run.equilibration_steps=20

if [ "$LONG" -gt 0 ]; then
    echo "== conservation over $LONG steps of the multiscale box on 4 ranks (relative 1e-12)"
    "${MPIRUN[@]}" 4 "$BIN" run examples/multiscale_sec5.toml --out "$OUT/conservation" --threads 1 \
        -q --set run.equilibration_steps=0 --set run.steps="$LONG"
    python3 - "$OUT/conservation/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
dm = abs(s["mass_final"] - s["mass_initial"]) / s["mass_initial"]
dp = max(abs(a - b) for a, b in zip(s["momentum_final"], s["momentum_initial"])) / s["momentum_scale"]
ds = abs(s["solute_relative_change"])
print(f"  {s['ranks']} ranks, {s['steps']} steps, {s['splits']} splits, {s['merges']} merges: "
      f"mass {dm:.1e}, momentum {dp:.1e} (of Σ m|v|), solute {ds:.1e}")
if max(dm, dp, ds) > 1e-12:
    sys.exit("not conserved to 1e-12")
PY
fi
echo "mpi-run-check: ok"
