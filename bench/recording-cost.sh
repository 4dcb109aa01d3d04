#!/usr/bin/env bash
# What the Rerun recording costs a run (BENCHMARKS.md, "Recording cost"): the same design
# run by `sealdem run` three ways,
#   off   --no-recording
#   file  recording.rrd only (the default)
#   grpc  recording.rrd and a stream to a local Rerun gRPC proxy (--rerun-connect), the
#         proxy being `rerun --serve-grpc --bind 127.0.0.1` of the venv scripts/rerun-venv
#         makes (no viewer attached; it buffers what it gets, as sealdem serve's endpoint does)
# at each frame rate given, REPEATS rounds with the three ways interleaved in every round
# (so that a change in the machine's load hits them alike). Prints one Markdown row per
# frame rate and way, medians over the rounds: the whole process's wall time and CPU time
# (user + system, all its threads: the recording's encoder, writer and gRPC threads
# included), the run loop's own `wall_seconds` (summary.json), frames logged, the size of
# recording.rrd, and the extra wall and CPU time over `off` in per cent of `off`. On a
# machine shared with other work the wall times are noisy; the CPU times much less so.
#   bench/recording-cost.sh [PRESET] [RATES] [REPEATS]    default: quick "200 4000" 3
#   SET="run.duration_s=0.01 ..." adds design overrides; THREADS (default: all cores);
#   SEALDEM_BIN=path times that binary instead of building the release one.
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-quick}"
rates="${2:-200 4000}"
repeats="${3:-3}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/sealdem-target}"
bin="${SEALDEM_BIN:-}"   # a sealdem binary to time instead of building the release one
if [ -z "$bin" ]; then
    cargo build --release --locked -p sealdem >&2
    bin="$CARGO_TARGET_DIR/release/sealdem"
fi
venv="$(scripts/rerun-venv)"
work="out/recording-cost"
rm -rf "$work"
mkdir -p "$work"

# A free port on 127.0.0.1 for the proxy, which is bound explicitly there (its default
# would be every interface).
port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$venv/bin/rerun" --serve-grpc --bind 127.0.0.1 --port "$port" >"$work/proxy.log" 2>&1 &
proxy=$!
# `rerun` is a Python launcher that starts the native binary: stop both.
stop_proxy() { pkill -P "$proxy" 2>/dev/null || true; kill "$proxy" 2>/dev/null || true; }
trap stop_proxy EXIT
python3 - "$port" <<'PY'
import socket, sys, time
end = time.time() + 30
while True:
    try:
        socket.create_connection(("127.0.0.1", int(sys.argv[1])), timeout=1).close()
        break
    except OSError:
        if time.time() > end:
            sys.exit("the Rerun proxy did not start listening")
        time.sleep(0.2)
PY
url="rerun+http://127.0.0.1:$port/proxy"

sets=()
for s in ${SET:-}; do sets+=(--set "$s"); done
threads=()
if [ -n "${THREADS:-}" ]; then threads=(--threads "$THREADS"); fi

printf 'rate\tway\tround\tprocess_s\tcpu_s\tloop_s\tframes\trrd_bytes\tload\n' >"$work/runs.tsv"
for round in $(seq 1 "$repeats"); do
    for rate in $rates; do
        for way in off file grpc; do
            out="$work/$rate-$way-$round"
            extra=()
            case "$way" in
                off) extra=(--no-recording) ;;
                grpc) extra=(--rerun-connect "$url") ;;
            esac
            python3 - "$rate" "$way" "$round" "$out" "$bin" run --preset "$preset" --out "$out" \
                --quiet "${threads[@]}" --set "run.frame_rate_hz=$rate" "${sets[@]}" "${extra[@]}" \
                >>"$work/runs.tsv" <<'PY'
import json, os, subprocess, sys, time
rate, way, rnd, out = sys.argv[1:5]
load = open("/proc/loadavg").read().split()[0]
t0 = time.monotonic()
child = subprocess.Popen(sys.argv[5:])
_, status, usage = os.wait4(child.pid, 0)
wall = time.monotonic() - t0
assert os.waitstatus_to_exitcode(status) == 0, f"{sys.argv[5:]} failed"
s = json.load(open(os.path.join(out, "summary.json")))
assert s["status"] == "done", s["status"]
rec = s.get("recording") or {}
rrd = os.path.join(out, "recording.rrd")
size = os.path.getsize(rrd) if os.path.exists(rrd) else 0
print(f"{rate}\t{way}\t{rnd}\t{wall:.3f}\t{usage.ru_utime + usage.ru_stime:.3f}\t"
      f"{s['wall_seconds']:.3f}\t{rec.get('particle_frames', 0)}\t{size}\t{load}")
PY
        done
    done
done
stop_proxy

python3 - "$work/runs.tsv" "$preset" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1]), delimiter="\t"))
print(f"preset {sys.argv[2]}, {len({r['round'] for r in rows})} rounds, medians")
print()
print("| frame rate (Hz) | way | frames | recording.rrd (MB) | wall (s) | CPU (s) | run loop (s) | wall cost | CPU cost |")
print("|---|---|---|---|---|---|---|---|---|")
for rate in dict.fromkeys(r["rate"] for r in rows):
    med = {}
    for way in ("off", "file", "grpc"):
        rs = [r for r in rows if r["rate"] == rate and r["way"] == way]
        med[way] = {k: statistics.median(float(r[k]) for r in rs)
                    for k in ("process_s", "cpu_s", "loop_s", "frames", "rrd_bytes")}
    def cost(way, k):
        return "—" if way == "off" else f"{100 * (med[way][k] / med['off'][k] - 1):+.1f} %"
    for way in ("off", "file", "grpc"):
        m = med[way]
        print(f"| {rate} | {way} | {m['frames']:.0f} | {m['rrd_bytes'] / 1e6:.2f} | "
              f"{m['process_s']:.1f} | {m['cpu_s']:.1f} | {m['loop_s']:.1f} | "
              f"{cost(way, 'process_s')} | {cost(way, 'cpu_s')} |")
loads = [float(r["load"]) for r in rows]
print()
print(f"load average at the start of the runs: {min(loads):.1f} to {max(loads):.1f}")
PY
