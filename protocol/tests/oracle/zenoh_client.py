"""A Python eclipse-zenoh client of the link, written from protocol/README.md alone.

Usage: zenoh_client.py ENDPOINT VEHICLE SECONDS

Connects to ENDPOINT, subscribes to the vehicle's telemetry and down camera as the ground
station hears them without an emulator (the vehicle's tx keys), prints one JSON line per
sample it decoded, and publishes one operator command ("start", seq 1) on the ground
station's command key every 0.1 s. Exits after SECONDS.
"""

import json
import struct
import sys
import threading
import time

import zenoh

HEADER = "<4sBBHIQHHffff"  # protocol/README.md, "Camera frames"
_print_lock = threading.Lock()  # callbacks run on zenoh's threads


def emit(record):
    with _print_lock:
        print(json.dumps(record), flush=True)


def main():
    endpoint, vehicle, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    prefix = f"tauflow/{vehicle}"

    def on_telemetry(sample):
        t = json.loads(sample.payload.to_bytes())
        emit({"telemetry": {"t_us": t["t_us"], "mode": t["mode"], "altitude_m": t["altitude_m"]}})

    def on_frame(sample):
        payload = sample.payload.to_bytes()
        magic, version, camera, _, seq, capture_us, width, height, fx, fy, cx, cy = \
            struct.unpack_from(HEADER, payload)
        pixels = payload[struct.calcsize(HEADER):]
        emit({"frame": {"magic": magic.decode(), "version": version, "camera": camera,
                        "seq": seq, "capture_us": capture_us, "width": width, "height": height,
                        "fx": fx, "pixels": len(pixels), "checksum": sum(pixels) % 65521}})

    with zenoh.open(conf) as session:
        session.declare_subscriber(f"{prefix}/vehicle/tx/telemetry", on_telemetry)
        session.declare_subscriber(f"{prefix}/vehicle/tx/camera/down", on_frame)
        command = json.dumps({"seq": 1, "t_us": 0, "command": "start"})
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            session.put(f"{prefix}/gcs/tx/command", command)
            time.sleep(0.1)


if __name__ == "__main__":
    main()
