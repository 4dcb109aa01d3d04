#!/usr/bin/env bash
# Side by side with the peers (issue 6): the `sealdem bench` dense bed and dilute gas in
# sealdem, LIGGGHTS 3.8 and LAMMPS (Debian packages), with the same physics, particles and
# time step, in one run; prints particle-steps per second of each, the ratios, and the
# settled bed's 95 % height and coordination number next to LIGGGHTS's.
#   bench/peers.sh [PARTICLES] [STEPS] [DILUTE_STEPS] [REPEATS]   (defaults 20000 1000 2000 3)
# Extra options for bench/peers.py go in PEERS_OPTS (e.g. "--no-lammps", "--cases dense").
# Work files (inputs, logs, dumps, peers.json) go to PEERS_OUT (default out/peers).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/sealdem-target}"
need=()
command -v liggghts >/dev/null || need+=(liggghts)
command -v lmp >/dev/null || need+=(lammps)
if [ ${#need[@]} -gt 0 ]; then
  echo "installing ${need[*]} (Debian packages)" >&2
  apt-get update >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y "${need[@]}" >&2
fi
# SEALDEM_BIN: a sealdem binary to use instead of building one (e.g. a copy kept for a
# before/after comparison).
bin="${SEALDEM_BIN:-}"
if [ -z "$bin" ]; then
  cargo build --release --locked -p sealdem >&2
  bin="$CARGO_TARGET_DIR/release/sealdem"
fi
out="${PEERS_OUT:-out/peers}"
mkdir -p "$out"
# The machine's own scaling, read before every round (bench/noise.c; skipped without gcc).
noise=()
if command -v gcc >/dev/null; then
  gcc -O3 -pthread bench/noise.c -o "$out/noise"
  noise=(--noise "$out/noise")
fi
python3 bench/peers.py "$bin" "$out" "${noise[@]}" \
  --particles "${1:-20000}" --steps "${2:-1000}" --dilute-steps "${3:-2000}" \
  --repeats "${4:-3}" ${PEERS_OPTS:-}
