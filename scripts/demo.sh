#!/usr/bin/env bash
# Two DroneCAN nodes on the UDP multicast bus mcast:0, each printing what it hears from the
# other: node 10 plays an IMU (RawIMU at 5 Hz), node 20 an ESC controller (RawCommand at
# 5 Hz). Both also publish the NodeStatus heartbeat. Runs for about 3 seconds.
set -euo pipefail
bin="${CARGO_TARGET_DIR:-target}/debug/tauflow-can"
bus="${DEMO_BUS:-mcast:0}"

imu='{"type":"uavcan.equipment.ahrs.RawIMU","fields":{"timestamp":{"usec":0},"integration_interval":0.002,
"rate_gyro_latest":[0.01,-0.02,0.0],"rate_gyro_integral":[0,0,0],"accelerometer_latest":[0.0,0.0,-9.81],
"accelerometer_integral":[0,0,0],"covariance":[]}}'
esc='{"type":"uavcan.equipment.esc.RawCommand","fields":{"cmd":[4096,4096,4096,4096]}}'

echo "== two DroneCAN nodes on $bus; decode the same traffic with: $bin monitor $bus"
"$bin" publish "$bus" --node-id 10 --rate-hz 5 --count 15 --echo --message "$imu" 2>&1 | sed -u 's/^/[node 10 hears] /' &
"$bin" publish "$bus" --node-id 20 --rate-hz 5 --count 15 --echo --message "$esc" 2>&1 | sed -u 's/^/[node 20 hears] /'
wait
