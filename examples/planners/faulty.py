#!/usr/bin/env python3
"""A planner that misbehaves on purpose, to see (and test) what graspsim does with each failure.

It answers like centroid.py for the first FAULTY_AFTER requests of each process (default 0), then
fails every later request in the way FAULTY_MODE (or the first argument) names:

  exit     writes a line to stderr and exits with status 3 without replying
  hang     writes a line to stderr and never replies (graspsim kills it after timeout_s)
  garbage  replies with a line that is not JSON
  nan      replies with a NaN coordinate (json.dumps writes the invalid token NaN)
  version  replies with "protocol": 2
  range    replies with a contact point 100 m away from the cloud
  error    replies with {"error": "..."} (the planner's own way to say it failed)
  ok       never fails

graspsim records each failure as the trial outcome planner_error, with the reason and this
script's stderr lines in `detail`, and starts a fresh process for the next request.
"""

import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import centroid  # noqa: E402  (the example beside this file)

centroid.log = lambda *args: None  # so that stderr holds only this script's own lines

MODES = ("exit", "hang", "garbage", "nan", "version", "range", "error", "ok")


def main():
    mode = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("FAULTY_MODE", "exit")
    if mode not in MODES:
        print(f"faulty.py: unknown mode {mode!r}; expected one of {', '.join(MODES)}", file=sys.stderr)
        sys.exit(2)
    good = int(os.environ.get("FAULTY_AFTER", "0"))
    answered = 0
    for line in sys.stdin:
        request = json.loads(line)
        rid = request.get("id")
        failing = answered >= good and mode != "ok"
        if failing:
            print(f"faulty.py: failing request {rid} on purpose ({mode})", file=sys.stderr, flush=True)
        reply = {"protocol": 1, "id": rid, "objects": centroid.plan(request)}
        if failing:
            if mode == "exit":
                sys.exit(3)
            if mode == "hang":
                while True:
                    time.sleep(60)
            if mode == "garbage":
                sys.stdout.write("this is not JSON {\n")
                sys.stdout.flush()
                answered += 1
                continue
            if mode == "nan":
                reply["objects"] = [{"p1": [float("nan"), 0.0, 0.0], "p2": [0.0, 0.05, 0.0], "roll_deg": 0.0}]
            elif mode == "version":
                reply["protocol"] = 2
            elif mode == "range":
                reply["objects"] = [{"p1": [0.0, 0.0, 0.0], "p2": [100.0, 0.0, 0.0], "roll_deg": 0.0}]
            elif mode == "error":
                reply = {"protocol": 1, "id": rid, "error": "failing on purpose"}
        answered += 1
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
