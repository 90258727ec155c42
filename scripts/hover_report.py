"""Summarises a hover run from the bench's truth file (JSON lines of VehicleTruth).

Usage: hover_report.py TRUTH.jsonl [TARGET_ALTITUDE_M]
Prints the altitude every 2 s, then the altitude error near the target, the tilt while
flying, and the state at the end.
"""

import json
import math
import sys


def main():
    path = sys.argv[1]
    target = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
    rows = [json.loads(line) for line in open(path)]
    print(f"{'t (s)':>6} {'altitude (m)':>13} {'roll (deg)':>11} {'pitch (deg)':>12} {'x, y (m)':>16}")
    for r in rows[::1000]:
        x, y, z = r["position_m"]
        roll, pitch, _ = (math.degrees(a) for a in r["attitude_rad"])
        print(f"{r['t_us'] / 1e6:6.1f} {-z:13.3f} {roll:11.2f} {pitch:12.2f} {x:7.2f}, {y:6.2f}")
    flying = [r for r in rows if -r["position_m"][2] > target / 2]
    if not flying:
        print("the vehicle never reached half the target altitude")
        return
    # The hover: from the first to the last sample within 3 % of the target altitude.
    near = [i for i, r in enumerate(rows) if abs(-r["position_m"][2] - target) < 0.03 * target]
    hover = rows[near[0]:near[-1] + 1] if near else []
    err = max(abs(-r["position_m"][2] - target) for r in hover) if hover else float("nan")
    tilt = max(max(abs(r["attitude_rad"][0]), abs(r["attitude_rad"][1])) for r in flying)
    last = rows[-1]
    print(f"{len(flying) / 500:.1f} s above {target / 2} m; hovering {len(hover) / 500:.1f} s within "
          f"{err * 100:.1f} cm of {target} m; "
          f"tilt within {math.degrees(tilt):.2f} deg; at the end: altitude {-last['position_m'][2]:.2f} m, "
          f"motors {last.get('esc_commands')}")


if __name__ == "__main__":
    main()
