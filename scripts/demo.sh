#!/usr/bin/env bash
# The main job, for now the largest working piece: the closed hover loop over DroneCAN.
# The vehicle arms and takes off to 1.0 m by itself (--autostart); the bench simulates 20 s
# in lockstep on the UDP multicast bus; a bus monitor decodes a sample of the traffic.
# Outputs go to runs/demo/ (DEMO_OUT to change; DEMO_BUS for another bus).
set -euo pipefail
bin="${CARGO_TARGET_DIR:-target}/debug"
bus="${DEMO_BUS:-mcast:0}"
out="${DEMO_OUT:-runs/demo}"
python="${TAUFLOW_PYTHON:-python3}"
mkdir -p "$out"

"$bin/vehicle" --can "$bus" --config config/vehicle.toml --link off --autostart 2>"$out/vehicle.log" &
vehicle=$!
trap 'kill "$vehicle" 2>/dev/null || true' EXIT
"$bin/tauflow-can" monitor "$bus" --count 12 >"$out/can-sample.txt" 2>/dev/null &

echo "== hover loop on $bus: bench (lockstep, 20 s) + vehicle (autostart to 1.0 m)"
"$bin/bench" run --link off --can "$bus" --mode lockstep --duration 20 --seed 1 \
    --config config/bench.toml --vehicle-config config/vehicle.toml \
    --truth "$out/truth.jsonl" --summary "$out/summary.json"

echo "== the first transfers on the bus, decoded ($out/can-sample.txt):"
cut -c1-150 "$out/can-sample.txt"
echo "== the flight, from the bench's ground truth:"
"$python" scripts/hover_report.py "$out/truth.jsonl"
echo "== files: $out/truth.jsonl (truth per IMU sample), $out/summary.json, $out/vehicle.log"
