#!/usr/bin/env bash
# Kill-and-resume soak (issue #16): a multiscale run — the paper's Sec. VI set-up
# (examples/multiscale_sec6.toml at a 25 × 25 cross-section: walls with a Dirichlet φ event,
# a resolution interface with splits and merges, profiles) — run twice:
#   reference  uninterrupted, one thread;
#   killed     killed with SIGKILL at KILLS random moments and each time resumed in place from its
#              last checkpoint (`--restart OUT/checkpoint.mmx --out OUT --overwrite`), alternating
#              1 and 2 threads between segments.
# Both must end with the same trajectory_hash, the same summary.json (but for wall time, threads
# and restarted_from_step), and byte-identical profiles, thermo log and histograms.
#
#   scripts/soak.sh                                   # the full soak: 2×10⁵ steps, 20 kills
#   scripts/soak.sh --steps 4000 --kills 5 --every 100 --out /tmp/soak   # the CI version (~1 min)
#
# Options: --steps N (total steps, equilibration's 2000 included; default 200000), --kills K
# (default 20), --every C (checkpoint interval, default 500), --out DIR (default results/soak),
# --bin PATH (default target/release/mesomix, built if missing), --seed S (kill moments; default
# from the clock, printed). Prints one line per kill and a verdict; exit code 0 only if the runs
# agree and every kill happened.
set -euo pipefail
cd "$(dirname "$0")/.."

steps=200000 kills=20 every=500 out=results/soak bin=target/release/mesomix seed=
while [ $# -gt 0 ]; do
    case "$1" in
    --steps) steps=$2; shift 2 ;;
    --kills) kills=$2; shift 2 ;;
    --every) every=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    -h | --help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
done
eq=2000
if [ "$steps" -le "$eq" ]; then
    echo "soak.sh: --steps $steps must exceed the $eq equilibration steps" >&2
    exit 2
fi
if [ ! -x "$bin" ]; then
    cargo build --release -q -p mesomix
fi
seed=${seed:-$(date +%s)}
RANDOM=$seed

cfg=examples/multiscale_sec6.toml
set_args=(
    --set 'box.lengths=[25.0,25.0,200.0]'
    --set 'lattice.0.hi=[25.0,25.0,20.0]' --set 'lattice.0.cells=[5,5,4]'
    --set 'lattice.1.hi=[25.0,25.0,100.0]' --set 'lattice.1.cells=[5,5,16]'
    --set 'lattice.2.hi=[25.0,25.0,181.25]' --set 'lattice.2.cells=[4,4,13]'
    --set 'lattice.3.hi=[25.0,25.0,200.0]' --set 'lattice.3.cells=[4,4,3]'
    --set "run.equilibration_steps=$eq" --set "run.steps=$((steps - eq))"
    --set "output.checkpoint_every=$every"
    --set 'profile.0.window=100.0'
)
mkdir -p "$out"
ref=$out/reference killed=$out/killed
rm -rf "$ref" "$killed"

# The time one step takes here, from a short run: the kill moments are drawn from it.
calib=$out/calibration
rm -rf "$calib"
t0=$(date +%s.%N)
"$bin" run "$cfg" "${set_args[@]}" --set run.steps=200 --set run.equilibration_steps=0 --set event.0.at_time=5.0 \
    --out "$calib" --threads 1 -q
t1=$(date +%s.%N)
step_s=$(python3 -c "print(($t1 - $t0) / 200)")
rm -rf "$calib"
# Each segment lives a uniform random time in (0, gap): on average half of the run's share of a
# kill, so that every kill lands before the run ends (a moment can fall anywhere: during start-up,
# a step, a checkpoint write, the final outputs).
gap_ms=$(python3 -c "print(max(200, int(1000 * $step_s * $steps / $kills)))")
echo "soak: $steps steps, checkpoint every $every, $kills kills (seed $seed); ~${step_s}s/step here, segments up to ${gap_ms} ms"

"$bin" run "$cfg" "${set_args[@]}" --out "$ref" --threads 1 -q >"$out/reference.log" 2>&1 &
ref_pid=$!

# The step the checkpoint at $1 holds, checked by `mesomix checkpoint` (fails on a bad file).
ckpt_step() {
    "$bin" checkpoint "$1" --step
}

done_kills=0
segment=0
resumes=()
while :; do
    args=(--out "$killed" --threads $((segment % 2 + 1)) -q)
    from=0
    if [ -f "$killed/checkpoint.mmx" ]; then
        cp "$killed/checkpoint.mmx" "$out/resume.mmx"
        from=$(ckpt_step "$out/resume.mmx")
        args+=(--restart "$out/resume.mmx" --overwrite)
    else
        rm -rf "$killed"
    fi
    "$bin" run "$cfg" "${set_args[@]}" "${args[@]}" >"$out/segment.log" 2>&1 &
    pid=$!
    if [ "$done_kills" -ge "$kills" ]; then
        wait "$pid" || { cat "$out/segment.log" >&2; echo "soak: the last segment failed" >&2; exit 1; }
        resumes+=("$from")
        echo "segment $segment: from step $from, ran to the end"
        break
    fi
    ms=$(( (RANDOM * 32768 + RANDOM) % gap_ms + 1 ))
    sleep "$(python3 -c "print($ms / 1000)")"
    if kill -0 "$pid" 2>/dev/null; then
        kill -KILL "$pid"
        wait "$pid" 2>/dev/null || true
        done_kills=$((done_kills + 1))
        resumes+=("$from")
        echo "segment $segment: from step $from, killed after $ms ms (kill $done_kills)"
    else
        wait "$pid" || { cat "$out/segment.log" >&2; echo "soak: a segment failed" >&2; exit 1; }
        echo "segment $segment: finished before its kill ($done_kills of $kills kills done)" >&2
        echo "soak: FAIL — the run ended before all kills; give more --steps or fewer --kills" >&2
        kill "$ref_pid" 2>/dev/null || true
        exit 1
    fi
    segment=$((segment + 1))
done
rm -f "$out/resume.mmx"

wait "$ref_pid" || { cat "$out/reference.log" >&2; echo "soak: the reference run failed" >&2; exit 1; }

# Compare: summary.json (but for wall time, threads, restart), profiles, thermo log, histograms.
python3 - "$ref" "$killed" <<'PY'
import json, os, sys
ref, killed = sys.argv[1], sys.argv[2]
skip = {"wall_seconds", "particle_steps_per_second", "pair_updates_per_second", "threads",
        "restarted_from_step", "peak_memory_bytes", "memory_estimate_bytes"}
a = json.load(open(os.path.join(ref, "summary.json")))
b = json.load(open(os.path.join(killed, "summary.json")))
bad = [k for k in sorted(set(a) | set(b)) if k not in skip and a.get(k) != b.get(k)]
files = []
for d, _, names in os.walk(ref):
    for n in names:
        if n.endswith(".csv"):
            files.append(os.path.relpath(os.path.join(d, n), ref))
for f in sorted(files):
    p, q = os.path.join(ref, f), os.path.join(killed, f)
    if not os.path.exists(q) or open(p, "rb").read() != open(q, "rb").read():
        bad.append(f)
print(f"reference hash {a['trajectory_hash']}, killed-and-resumed hash {b['trajectory_hash']}")
print(f"splits {b['splits']}, merges {b['merges']}, events fired {len(b['events_fired'])}, "
      f"{len(files)} CSV files compared ({', '.join(sorted(files)[:4])}, …)")
if bad:
    print("soak: FAIL — differ: " + ", ".join(bad))
    sys.exit(1)
print("soak: PASS — summary, profiles, thermo log and histograms identical")
PY
echo "soak: $done_kills kills, resumed from steps ${resumes[*]}"
