#!/usr/bin/env bash
# The main job: the `course` scenario in lockstep. The bench starts the vehicle and the ground
# station itself; the vehicle takes off, the frontal displacement stops before a box (S_o),
# slides past it (S1), goes on, stops before a low wall (S_o), slides until blocked (S2),
# climbs over (S3) and goes on, then the operator's script stops and lands it. A bus monitor
# decodes a sample of the CAN traffic meanwhile, and pydronecan, a peer implementation, decodes
# all of it and lists the nodes by the names they give (GetNodeInfo), as the DroneCAN GUI Tool.
# Outputs go to runs/demo/ (DEMO_OUT to change; DEMO_BUS and DEMO_ZENOH for other addresses).
set -euo pipefail
bin="${CARGO_TARGET_DIR:-target}/debug"
bus="${DEMO_BUS:-mcast:0}"
zenoh="${DEMO_ZENOH:-tcp/127.0.0.1:7447}"
out="${DEMO_OUT:-runs/demo}"
python="${TAUFLOW_PYTHON:-python3}"
mkdir -p "$out"

"$bin/tauflow-can" monitor "$bus" --count 12 >"$out/can-sample.txt" 2>/dev/null &
monitor=$!
"$python" scripts/dronecan_survey.py "$bus" >"$out/dronecan-survey.txt" 2>"$out/dronecan-survey.log" &
survey=$!
trap 'kill "$monitor" "$survey" 2>/dev/null || true' EXIT

echo "== bench run scenarios/course.toml (lockstep; CAN on $bus, zenoh on $zenoh)"
status=0
"$bin/bench" run scenarios/course.toml --can "$bus" --zenoh-listen "$zenoh" --out "$out" \
    2>"$out/bench.log" || status=$?
run="$out/course/default-seed1"

echo "== the navigation's transitions (the ground station's log, $run/groundstation.log):"
grep -E "navigation" "$run/groundstation.log" | sed 's/^.*INFO [a-z:]*: //' | cut -c1-140 || true
echo "== the first transfers on the CAN bus, decoded ($out/can-sample.txt):"
cut -c1-120 "$out/can-sample.txt"
kill -TERM "$survey" 2>/dev/null || true
wait "$survey" 2>/dev/null || echo "   (pydronecan could not decode some transfers: see below)"
echo "== what pydronecan heard on the bus ($out/dronecan-survey.txt):"
cat "$out/dronecan-survey.txt"
echo "== the score ($run/score.json):"
"$python" - "$run/score.json" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"  modes: {' -> '.join(s['modes'])}")
print(f"  collisions: {s['collisions']}, least distance to an obstacle: {s['min_obstacle_distance_m']:.2f} m")
print(f"  completed: {s['completed']} in {s['time_to_complete_s']:.1f} s of simulation; failsafes: {s['failsafes']}")
print(f"  missed: {s['failures'] or 'nothing'}")
EOF
echo "== summary: $out/course/summary.json"
echo "== the run's files (truth, camera truth, guidance, telemetry, logs): $run/"
echo "== the recording, for Foxglove (File > Open local file; layout foxglove/layout.json): $run/run.mcap"
echo "== the report, with its plots: $run/report.md"
exit "$status"
