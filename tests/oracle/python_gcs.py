"""A minimal ground station in Python, written from protocol/README.md alone: the documented
schema is the contract.

Usage: python_gcs.py ENDPOINT VEHICLE TIMEOUT_S

Connects to the bench's zenoh hub, reads the vehicle's telemetry as the link delivers it
(gcs/rx/telemetry), keeps the uplink alive with heartbeats (gcs/tx/heartbeat, 10 Hz), and
once the vehicle hovers sends `start` (seq 1) then `stop` (seq 2), each resent until the
telemetry acknowledges it. Prints one JSON object when the vehicle is disarmed again:
{"modes": [modes seen, in order], "acks": [{seq, accepted, reason}], "done": true}.
"""

import json
import sys
import threading
import time

import zenoh


def main():
    endpoint, vehicle, timeout_s = sys.argv[1], sys.argv[2], float(sys.argv[3])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    prefix = f"tauflow/{vehicle}"
    lock = threading.Lock()
    state = {"telemetry": None, "modes": [], "acks": {}}

    def on_telemetry(sample):
        t = json.loads(sample.payload.to_bytes())
        with lock:
            state["telemetry"] = t
            if not state["modes"] or state["modes"][-1] != t["mode"]:
                state["modes"].append(t["mode"])
            ack = t.get("last_command")
            if ack is not None:
                state["acks"][ack["seq"]] = ack

    with zenoh.open(conf) as session:
        session.declare_subscriber(f"{prefix}/gcs/rx/telemetry", on_telemetry)
        heartbeat = session.declare_publisher(f"{prefix}/gcs/tx/heartbeat")
        command = session.declare_publisher(f"{prefix}/gcs/tx/command")
        plan = [(1, "start", "hovering"), (2, "stop", "displacement")]
        step, seq_hb, last_send = 0, 0, 0.0
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with lock:
                t = state["telemetry"]
                acks = dict(state["acks"])
            now_us = t["t_us"] if t else 0
            heartbeat.put(json.dumps({"t_us": now_us, "seq": seq_hb}))
            seq_hb += 1
            if t is not None and step < len(plan):
                seq, word, needs = plan[step]
                if seq in acks:
                    step += 1
                elif t["mode"] == needs and time.monotonic() - last_send > 0.5:
                    command.put(json.dumps({"seq": seq, "t_us": now_us, "command": word}))
                    last_send = time.monotonic()
            if step == len(plan) and t is not None and t["mode"] == "disarmed":
                with lock:
                    result = {"modes": state["modes"], "acks": list(state["acks"].values()), "done": True}
                print(json.dumps(result), flush=True)
                return
            time.sleep(0.1)
    with lock:
        print(json.dumps({"modes": state["modes"], "acks": list(state["acks"].values()), "done": False}), flush=True)
    sys.exit(1)


if __name__ == "__main__":
    main()
