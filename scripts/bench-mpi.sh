#!/usr/bin/env bash
# Strong scaling of a decomposed run (issue #18): the reference fluid (MODEL §10, examples/flow_case2
# at N = n³ with the lattice spacing 5, solute on or off) on R MPI ranks × T threads against the
# one-process run with T threads, each pair in one mpirun job (examples/mpi_run: the decomposed run,
# then the one-process run on rank 0, same steps; the two must be bit-identical or the job fails).
# Prints each pair's times and the median ratio. With --lammps LMP (../shared/tools/build-lammps-sdpd
# prints the path), each round also runs LAMMPS's SDPD on 1 and on `--ranks` ranks
# (../shared/tools/in.sdpd_bench, same N, steps and skin 0.2; solute off), side by side.
#
# With --cli, each pair is two whole `mesomix run` processes instead (one process, then `mpirun -n
# R mesomix run`, the runner's gathers for statistics and the outputs included; times are the
# stepping loops' `wall_seconds` of summary.json, whose other keys the two runs must share).
#
# With --ceiling (and --cli), each round also runs R independent one-process runs of 1/R of the
# system side by side (the box cut into R slabs along z, each slab its own periodic box, each run
# pinned to its own core with taskset): a decomposition with no ghosts, no messages and no waiting
# but the slowest run, so the one-process time over the slowest of them is the most R ranks could
# give on this machine (the cores' shared caches and memory included).
#
# Usage: scripts/bench-mpi.sh [--n 20] [--steps 300] [--ranks 2] [--threads 1] [--pairs 5] [--solute off|split] [--lammps LMP] [--cli [--ceiling]]
# Needs the mpi feature's packages (Debian: libopenmpi-dev openmpi-bin libclang-dev).
set -euo pipefail
cd "$(dirname "$0")/.."
n=20 steps=300 ranks=2 threads=1 pairs=5 solute=off lammps= cli= ceiling=
while [ $# -gt 0 ]; do
    case "$1" in
        --n) n=$2; shift 2 ;;
        --steps) steps=$2; shift 2 ;;
        --ranks) ranks=$2; shift 2 ;;
        --threads) threads=$2; shift 2 ;;
        --pairs) pairs=$2; shift 2 ;;
        --solute) solute=$2; shift 2 ;;
        --lammps) lammps=$2; shift 2 ;;
        --cli) cli=1; shift ;;
        --ceiling) ceiling=1; shift ;;
        *) echo "unknown option $1" >&2; exit 2 ;;
    esac
done
cargo build --release -q -p mesomix-run --features mpi --example mpi_run
[ -n "$cli" ] && cargo build --release -q -p mesomix --features mpi
l=$((5 * n))
sets=(--set "box.lengths=[$l.0,$l.0,$l.0]" --set "lattice.0.hi=[$l.0,$l.0,$l.0]"
      --set "lattice.0.cells=[$n,$n,$n]" --set neighbour.skin=0.2)
if [ "$solute" = off ]; then sets+=(--set concentration.scheme=off); fi
echo "# $(lscpu | grep 'Model name' | sed 's/  */ /g'); N = $((n * n * n)), $steps steps, $ranks ranks × $threads threads vs 1 × $threads, solute $solute"
if [ -n "$ceiling" ]; then
    [ -n "$cli" ] || { echo "--ceiling needs --cli" >&2; exit 2; }
    [ $((n % ranks)) = 0 ] || { echo "--ceiling: n = $n is not a multiple of $ranks ranks" >&2; exit 2; }
    lz=$((l / ranks)) nz=$((n / ranks))
    slab=(--set "box.lengths=[$l.0,$l.0,$lz.0]" --set "lattice.0.hi=[$l.0,$l.0,$lz.0]"
          --set "lattice.0.cells=[$n,$n,$nz]" --set neighbour.skin=0.2)
    if [ "$solute" = off ]; then slab+=(--set concentration.scheme=off); fi
    cores=$(nproc)
fi
ratios=() ceilings=()
for k in $(seq "$pairs"); do
    if [ -n "$cli" ]; then
        run=(run examples/flow_case2.toml --threads "$threads" -q --overwrite "${sets[@]}"
             --set run.equilibration_steps=0 --set run.steps="$steps")
        target/release/mesomix "${run[@]}" --out target/bench-cli-1
        OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun --oversubscribe \
            -x OMPI_MCA_mpi_yield_when_idle=1 -n "$ranks" target/release/mesomix "${run[@]}" \
            --out "target/bench-cli-$ranks"
        read -r one many < <(python3 - target/bench-cli-1 "target/bench-cli-$ranks" <<'PY'
import json, sys
a, b = (json.load(open(f"{d}/summary.json")) for d in sys.argv[1:3])
loose = {"ranks", "threads", "wall_seconds", "particle_steps_per_second", "pair_updates_per_second"}
if {k: v for k, v in a.items() if k not in loose} != {k: v for k, v in b.items() if k not in loose}:
    sys.exit("the distributed run's summary differs from the one-process run's")
print(a["wall_seconds"], b["wall_seconds"])
PY
)
        out=""
        if [ -n "$ceiling" ]; then
            pids=()
            for s in $(seq 0 $((ranks - 1))); do
                taskset -c $((s % cores)) target/release/mesomix run examples/flow_case2.toml \
                    --threads "$threads" -q --overwrite "${slab[@]}" --set run.equilibration_steps=0 \
                    --set run.steps="$steps" --out "target/bench-cli-slab-$s" &
                pids+=($!)
            done
            for p in "${pids[@]}"; do wait "$p"; done
            read -r slowest each < <(python3 - "$ranks" <<'PY'
import json, sys
t = [json.load(open(f"target/bench-cli-slab-{s}/summary.json"))["wall_seconds"] for s in range(int(sys.argv[1]))]
print(max(t), "/".join(f"{x:.2f}" for x in t))
PY
)
            c=$(python3 -c "print(f'{$one / $slowest:.3f}')")
            ceilings+=("$c")
            echo "        $ranks independent slabs side by side: $each s, ceiling $c"
        fi
    else
        out=$(OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 RAYON_NUM_THREADS=$threads \
            mpirun --oversubscribe -x RAYON_NUM_THREADS -x OMPI_MCA_mpi_yield_when_idle=1 -n "$ranks" \
            target/release/examples/mpi_run examples/flow_case2.toml "$steps" "${sets[@]}")
        line=$(grep "one process:" <<<"$out")
        one=$(sed 's/.*one process: \([0-9.]*\) s.*/\1/' <<<"$line")
        many=$(sed 's/.*ranks: \([0-9.]*\) s.*/\1/' <<<"$line")
    fi
    r=$(python3 -c "print(f'{$one / $many:.3f}')")
    ratios+=("$r")
    echo "pair $k: one process $one s, $ranks ranks $many s, speed-up $r"
    [ "$k" = 1 ] && [ -n "$out" ] && grep -E "rank [0-9]+:|exchange:" <<<"$out"
    if [ -n "$lammps" ]; then
        input=${LAMMPS_INPUT:-../shared/tools/in.sdpd_bench}
        for np in 1 "$ranks"; do
            OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun --oversubscribe -np "$np" \
                "$lammps" -in "$input" -var n "$n" -var nsteps "$steps" -var skin 0.2 -log none \
                -screen "target/lammps-$np.out" >/dev/null
        done
        l1=$(awk '/^Loop time/ {print $4}' target/lammps-1.out)
        lr=$(awk '/^Loop time/ {print $4}' "target/lammps-$ranks.out")
        echo "        LAMMPS 1 rank $l1 s, $ranks ranks $lr s; mesomix / LAMMPS: $(python3 -c "print(f'{$l1 / $one:.2f}× on 1, {$lr / $many:.2f}× on $ranks')")"
    fi
done
python3 -c "import statistics,sys; v=[float(x) for x in sys.argv[1:]]; print(f'median speed-up {statistics.median(v):.3f} over {len(v)} pairs (min {min(v):.3f}, max {max(v):.3f})')" "${ratios[@]}"
if [ -n "$ceiling" ]; then
    python3 -c "import statistics,sys; v=[float(x) for x in sys.argv[1:]]; print(f'median ceiling {statistics.median(v):.3f} (min {min(v):.3f}, max {max(v):.3f})')" "${ceilings[@]}"
    python3 -c "import statistics,sys; k=len(sys.argv)//2; a=[float(x) for x in sys.argv[1:k+1]]; b=[float(x) for x in sys.argv[k+1:]]; print(f'median of speed-up / ceiling per round {statistics.median(x / y for x, y in zip(a, b)):.3f}')" "${ratios[@]}" "${ceilings[@]}"
fi
