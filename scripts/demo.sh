#!/usr/bin/env bash
# The main job, for now the largest working piece: the three processes over DroneCAN and the
# emulated radio link, in lockstep. The ground station runs the base-station sequence (arm,
# take off to 1.0 m, start, stop, land) through a link with 100 ms latency, 20 ms jitter and
# 5 % bursty loss; a bus monitor decodes a sample of the CAN traffic.
# Outputs go to runs/demo/ (DEMO_OUT to change; DEMO_BUS and DEMO_ZENOH for other addresses).
set -euo pipefail
bin="${CARGO_TARGET_DIR:-target}/debug"
bus="${DEMO_BUS:-mcast:0}"
zenoh="${DEMO_ZENOH:-tcp/127.0.0.1:7447}"
out="${DEMO_OUT:-runs/demo}"
python="${TAUFLOW_PYTHON:-python3}"
mkdir -p "$out"

"$bin/vehicle" --can "$bus" --config config/vehicle.toml --zenoh-connect "$zenoh" 2>"$out/vehicle.log" &
vehicle=$!
"$bin/groundstation" --no-console --exit-after-script --zenoh-connect "$zenoh" \
    --script "arm; take_off 1.0; wait hover; start; wait 3s; stop; wait disarmed" \
    --telemetry-log "$out/telemetry.jsonl" >"$out/groundstation.out" 2>"$out/groundstation.log" &
gcs=$!
trap 'kill "$vehicle" "$gcs" 2>/dev/null || true' EXIT
"$bin/tauflow-can" monitor "$bus" --count 12 >"$out/can-sample.txt" 2>/dev/null &

echo "== bench (lockstep, 20 s) + vehicle + ground station, CAN on $bus, zenoh on $zenoh"
"$bin/bench" run --can "$bus" --zenoh-listen "$zenoh" --mode lockstep --duration 20 --seed 1 \
    --config config/bench.toml --vehicle-config config/vehicle.toml \
    --latency-ms 100 --jitter-ms 20 --burst-loss 0.05 \
    --truth "$out/truth.jsonl" --summary "$out/summary.json" 2>"$out/bench.log"
grep -E "bench finished|floor" "$out/bench.log" | sed 's/^.*INFO //' | cut -c1-160

echo "== the ground station's log ($out/groundstation.log):"
grep -E "script|command|vehicle" "$out/groundstation.log" | sed 's/^.*INFO [a-z:]*: //' | cut -c1-120
echo "== the first transfers on the CAN bus, decoded ($out/can-sample.txt):"
cut -c1-120 "$out/can-sample.txt"
echo "== the flight, from the bench's ground truth:"
"$python" scripts/hover_report.py "$out/truth.jsonl"
echo "== files in $out: truth.jsonl, telemetry.jsonl, summary.json (with the link's counters), *.log"
