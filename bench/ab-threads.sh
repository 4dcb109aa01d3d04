#!/usr/bin/env bash
# Two sealdem binaries one after the other on the same thread count, in ABBA order:
#
#     bench/ab-threads.sh ROUNDS CASE STEPS THREADS BIN_A BIN_B
#
# Each round runs `sealdem bench --case CASE --particles 20000 --steps STEPS --threads
# THREADS --json` of A then B (B then A in even rounds, so that neither always runs
# second), and prints the round's particle-steps per second and B/A; then the median ratio
# and each binary's median and best. For two threads, where bench/pair-ab.sh's two
# processes at once cannot be used (each would want both vCPUs). Calibrate with
# BIN_B = BIN_A first: the spread of that ratio is the noise of the machine.
set -euo pipefail
if [ $# -ne 6 ]; then
    sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
rounds=$1 case=$2 steps=$3 threads=$4 a=$5 b=$6
one() { # binary
    "$1" bench --case "$case" --particles 20000 --steps "$steps" --threads "$threads" --json \
        2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["runs"][0]["particle_steps_per_second"])'
}
for r in $(seq "$rounds"); do
    if [ $((r % 2)) = 1 ]; then x=$(one "$a"); y=$(one "$b"); else y=$(one "$b"); x=$(one "$a"); fi
    echo "$x $y"
done | python3 -c '
import statistics, sys
rows = [tuple(map(float, l.split())) for l in sys.stdin]
for k, (x, y) in enumerate(rows, 1):
    print(f"round {k}: A {x/1e6:.3f}  B {y/1e6:.3f}  x 10^6 particle-steps/s   B/A {y/x:.3f}")
a, b = [x for x, _ in rows], [y for _, y in rows]
print(f"median B/A over {len(rows)} rounds: {statistics.median(y/x for x, y in rows):.3f}; "
      f"A median {statistics.median(a)/1e6:.3f} best {max(a)/1e6:.3f}, "
      f"B median {statistics.median(b)/1e6:.3f} best {max(b)/1e6:.3f} x 10^6")
'
