#!/usr/bin/env bash
# Fault injection on a real file system (issue #16): a run writes into a small tmpfs that is
#   full-checkpoint  (16 MiB) filled up after the first checkpoint (the next periodic checkpoint fails),
#   full-frame       filled up while trajectory frames are being appended,
#   read-only        made read-only (chmod a-w) after the first checkpoint, the run as user nobody
#                    (root writes through permissions),
#   removed          deleted (the output directory) mid-run.
# Expected each time: exit code 1, the file and the reason named, no panic, and the last good
# checkpoint named and intact (`mesomix checkpoint` reads it back) where one was written.
# The same writers' faults at every single writer (through /dev/full) and corrupted checkpoints are
# in `cargo test` (crates/cli/tests/faults.rs, crates/run/tests/checkpoint_faults.rs).
#
#   scripts/faults.sh [--out DIR] [--bin PATH]      # needs root (mount); prints a table
set -euo pipefail
cd "$(dirname "$0")/.."
out=results/faults bin=target/release/mesomix
while [ $# -gt 0 ]; do
    case "$1" in
    --out) out=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    -h | --help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "faults.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
[ -x "$bin" ] || cargo build --release -q -p mesomix
mkdir -p "$out"
mnt=$(realpath "$out")/mnt
mkdir -p "$mnt"
if ! mount -t tmpfs -o size=16m tmpfs "$mnt" 2>/dev/null; then
    echo "faults.sh: cannot mount a tmpfs at $mnt (run as root); the same faults through" >&2
    echo "/dev/full run in cargo test (crates/cli/tests/faults.rs)" >&2
    exit 1
fi
# The binary and the input where user nobody can read them (the read-only case runs as nobody;
# the clone may sit in a directory only root can enter).
tools=$(mktemp -d)
chmod 755 "$tools"
cp "$bin" "$tools/mesomix"
cp examples/flow_case2.toml "$tools/flow_case2.toml"
chmod 755 "$tools/mesomix"
chmod 644 "$tools/flow_case2.toml"
bin=$tools/mesomix
cfg=$tools/flow_case2.toml
trap 'umount -l "$mnt" 2>/dev/null || true; rm -rf "$tools"' EXIT
fail=0
table="| fault | exit | what the user sees (first line) | last good checkpoint |\n|---|---|---|---|\n"

# run_case NAME SETS... : start the run in $mnt/NAME, wait for $marker, apply $fault, wait.
run_case() {
    local name=$1 marker=$2 fault=$3
    shift 3
    local dir=$mnt/$name
    # The read-only case runs as nobody, who may not enter the clone's directories: it writes
    # under the world-readable $tools instead (permissions, not the file system, are the fault).
    [ "$name" = read-only ] && dir=$tools/$name
    local sets=(--set run.equilibration_steps=0 --set run.steps=10000000 --set run.sample_every=10)
    for s in "$@"; do sets+=(--set "$s"); done
    local as=()
    if [ "$name" = read-only ]; then
        # Permissions bind everyone but root: run this one as nobody in a directory it owns.
        mkdir -p "$dir" && chown 65534:65534 "$dir"
        as=(setpriv --reuid=65534 --regid=65534 --clear-groups)
    fi
    "${as[@]}" "$bin" run "$cfg" "${sets[@]}" --out "$dir" --threads 1 -q 2>"$out/$name.err" &
    local pid=$! waited=0
    while [ ! -e "$dir/$marker" ]; do
        sleep 0.05
        waited=$((waited + 1))
        if ! kill -0 $pid 2>/dev/null || [ $waited -gt 1200 ]; then
            kill -9 $pid 2>/dev/null || true
            echo "faults.sh: $name: the run stopped or stalled before writing $marker:" >&2
            cat "$out/$name.err" >&2
            exit 1
        fi
    done
    sleep 0.3
    eval "$fault"
    local code=0
    for _ in $(seq 1 1200); do
        kill -0 $pid 2>/dev/null || break
        sleep 0.05
    done
    if kill -0 $pid 2>/dev/null; then
        kill -9 $pid
        echo "faults.sh: $name: the run did not stop within 60 s of the fault" >&2
        fail=1
    fi
    wait $pid || code=$?
    local err first ck
    err=$(cat "$out/$name.err")
    first=$(echo "$err" | head -1)
    if [ -f "$dir/checkpoint.mmx" ]; then
        ck=$("$bin" checkpoint "$dir/checkpoint.mmx" 2>&1 | sed -e "s|$mnt/||" -e "s|$tools/||") || ck="INVALID: $ck"
    else
        ck="none (removed with the directory)"
    fi
    local ok=yes
    [ "$code" = 1 ] || ok=no
    echo "$err" | grep -q "panicked" && ok=no
    echo "$err" | grep -q "cannot write" || ok=no
    case "$ck" in INVALID*) ok=no ;; esac
    if [ "$name" != removed ]; then
        echo "$err" | grep -q "the last good checkpoint is $dir/checkpoint.mmx" || ok=no
    fi
    [ $ok = yes ] || { fail=1; echo "faults.sh: $name: unexpected outcome:" >&2; echo "$err" >&2; }
    table+="| $name | $code | ${first//$mnt\//} | $ck |\n"
    chmod -R u+w "$dir" 2>/dev/null || true
    rm -rf "$dir" "$mnt/filler"
}

fill='dd if=/dev/zero of="$mnt/filler" bs=64k 2>/dev/null || true'
run_case full-checkpoint checkpoint.mmx "$fill" output.checkpoint_every=50
run_case full-frame checkpoint.mmx "$fill" output.checkpoint_every=50 output.xyz_every=5
run_case read-only checkpoint.mmx 'chmod a-w "$dir"' output.checkpoint_every=50
run_case removed checkpoint.mmx 'until rm -rf "$mnt/removed" 2>/dev/null; do sleep 0.01; done' output.checkpoint_every=50 output.xyz_every=5

printf "%b" "$table"
if [ $fail = 0 ]; then
    echo "faults: PASS — every fault stopped the run with a named error and kept the last good checkpoint"
else
    echo "faults: FAIL"
    exit 1
fi
