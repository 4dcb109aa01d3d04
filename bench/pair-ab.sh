#!/usr/bin/env bash
# Two sealdem binaries at the same time, one per vCPU, the vCPUs swapped every round:
#
#     bench/pair-ab.sh ROUNDS CASE STEPS BIN_A BIN_B
#
# Each round runs `sealdem bench --case CASE --particles 20000 --steps STEPS --threads 1
# --json` of A pinned to one vCPU and of B pinned to the other at once, so that a slow
# spell of a shared virtual machine hits both alike; prints each round's particle-steps
# per CPU second and B/A, then the median ratio. Interleaving one binary after the other
# (bench/threads.py) leaves the spells in; this pairs them out, at the price of the two
# runs sharing the last-level cache and memory bandwidth. Use CASE=lattice for a bed that
# needs no settling (each round then takes seconds). Calibrate with BIN_B = BIN_A first:
# the spread of that ratio is the noise of the machine.
set -euo pipefail
if [ $# -ne 5 ]; then
    sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
rounds=$1 case=$2 steps=$3 a=$4 b=$5
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
one() { # cpu binary out
    taskset -c "$1" "$2" bench --case "$case" --particles 20000 --steps "$steps" --threads 1 --json \
        2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["runs"][0]["particle_steps_per_cpu_second"])' >"$3"
}
for r in $(seq "$rounds"); do
    if [ $((r % 2)) = 1 ]; then ca=0 cb=1; else ca=1 cb=0; fi
    one $ca "$a" "$tmp/a" &
    one $cb "$b" "$tmp/b"
    wait
    echo "$(cat "$tmp/a") $(cat "$tmp/b")"
done | python3 -c '
import statistics, sys
rows = [tuple(map(float, l.split())) for l in sys.stdin]
for k, (x, y) in enumerate(rows, 1):
    print(f"round {k}: A {x/1e6:.3f}  B {y/1e6:.3f}  x 10^6 particle-steps per CPU s   B/A {y/x:.3f}")
print(f"median B/A over {len(rows)} rounds: {statistics.median(y/x for x, y in rows):.3f}")
'
