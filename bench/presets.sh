#!/usr/bin/env bash
# Wall time and particle count of every preset at its defaults (BENCHMARKS.md, "Presets"):
# `sealdem run --preset NAME` one after another, recording included, each into
# out/presets/NAME; then one Markdown row per preset from its summary.json (status, grains,
# sector, steps, dt, simulated time, wall seconds, particle-steps per second) and from
# /usr/bin/time (the process's CPU seconds, user + system), with the load average when it
# started. THREADS (default 1) is passed as --threads: on one thread the CPU seconds are the
# wall time the run would take on an idle core, which a shared machine's wall clock is not.
# It takes about an hour of CPU. A preset that fails its stability guard shows as `failed`
# with the check that fired.
#   [THREADS=N] bench/presets.sh [NAME ...]          (default: every preset)
#   bench/presets.sh --report [NAME ...]   only the table, of the presets already run
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/sealdem-target}"
threads="${THREADS:-1}"
report_only=0
if [ "${1:-}" = "--report" ]; then
    report_only=1
    shift
fi
if [ "$report_only" = 0 ]; then
    cargo build --release --locked -p sealdem >&2
fi
# A copy, so that a rebuild during the hour does not change the binary under the runs.
bin="$(mktemp -d)/sealdem"
cp "$CARGO_TARGET_DIR/release/sealdem" "$bin"

if [ "$#" -eq 0 ]; then
    set -- $("$bin" presets | python3 -c 'import json, sys; print(" ".join(json.load(sys.stdin)))')
fi
mkdir -p out/presets
for name in "$@"; do
    [ "$report_only" = 1 ] && break
    cut -d' ' -f1 /proc/loadavg > "out/presets/$name.load"
    /usr/bin/time -f '%U %S' -o "out/presets/$name.cpu" \
        "$bin" run --preset "$name" --out "out/presets/$name" --threads "$threads" --quiet || true
done
python3 - "$@" <<'PY'
import json, sys
print("| preset | status | grains | sector | steps | dt (s) | simulated (s) | wall (s) | CPU (s) | particle-steps per CPU-second | load at start |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for name in sys.argv[1:]:
    s = json.load(open(f"out/presets/{name}/summary.json"))
    load = open(f"out/presets/{name}.load").read().strip()
    user, system = open(f"out/presets/{name}.cpu").read().split()[-2:]
    cpu = float(user) + float(system)
    steps = s["particle_steps_per_second"] * s["wall_seconds"]
    status = s["status"]
    if status != "done":
        f = s["stability"].get("failure") or {}
        status += f" ({f.get('check', '?')} at t = {f.get('time', float('nan')):.3g} s)"
    print(f"| {name} | {status} | {s['particles']} | {s['sector_deg']:.0f}° | {s['steps']} | "
          f"{s['dt']:.3g} | {s['simulated_time_s']:.3g} | {s['wall_seconds']:.0f} | {cpu:.0f} | "
          f"{steps / cpu:.3g} | {load} |")
PY
