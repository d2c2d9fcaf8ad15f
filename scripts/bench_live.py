#!/usr/bin/env python3
"""The live view's cost to the loop: `edan daemon --pace P --max-ticks N --record` in the door
scene, without a live view, with one and no client, and with a client subscribed to every
channel (a Foxglove WebSocket client written from the protocol, as in tests/python/test_live.py).
Prints the daemon's own tick statistics and record drops, and the wall time, per case.

    .venv/bin/python scripts/bench_live.py [--ticks 30000] [--repeat 3] [--pace 0]
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time

from websockets.sync.client import connect

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EDAN = os.path.join(ROOT, "target", "release", "edan")


def client(addr, stop, counts):
    with connect(f"ws://{addr}", subprotocols=["foxglove.sdk.v1"], open_timeout=10, max_size=None) as ws:
        chans, subscribed = {}, False
        while not stop.is_set():
            try:
                m = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:
                return
            if isinstance(m, str):
                msg = json.loads(m)
                if msg["op"] == "advertise":
                    for c in msg["channels"]:
                        chans[c["id"]] = c["topic"]
                    subs = [{"id": i, "channelId": cid} for i, cid in enumerate(chans)]
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    subscribed = True
            elif subscribed:
                counts["messages"] = counts.get("messages", 0) + 1
                counts["bytes"] = counts.get("bytes", 0) + len(m)


def run(ticks, live, with_client, tmp, pace):
    ns = f"bl{os.getpid()}{int(time.time() * 1000) % 100000}"
    args = [EDAN, "daemon", "--namespace", ns, "--pace", str(pace), "--max-ticks", str(ticks), "--record", os.path.join(tmp, f"{ns}.mcap")]
    if live:
        args += ["--foxglove", "127.0.0.1:0"]
    t0 = time.time()
    d = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)
    stop, counts, th, lines = threading.Event(), {}, None, []
    for line in d.stderr:
        lines.append(line)
        m = re.search(r"live view on ws://(\S+)", line)
        if m and with_client:
            th = threading.Thread(target=client, args=(m.group(1), stop, counts))
            th.start()
    d.wait()
    wall = time.time() - t0
    stop.set()
    if th:
        th.join()
    text = "".join(lines)
    st = re.search(r"max tick ([\d.]+) µs, deadline misses (\d+), record drops (\d+)", text)
    pct = re.search(r"p50 (\d+) µs, p99 (\d+) µs, p99.9 (\d+) µs", text)
    return {"wall_s": round(wall, 2), "p50_us": int(pct.group(1)), "p99_us": int(pct.group(2)), "p999_us": int(pct.group(3)),
            "record_drops": int(st.group(3)), "client_messages": counts.get("messages", 0), "client_mb": round(counts.get("bytes", 0) / 1e6, 1)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=30000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pace", type=float, default=0.0, help="the daemon's lockstep pace (0: as fast as possible, 1: real time)")
    a = ap.parse_args()
    if not os.path.exists(EDAN):
        sys.exit(f"{EDAN}: build it first (cargo build --release -p edan-cli)")
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.repeat):
            for name, live, cl in [("no live view", False, False), ("live view, no client", True, False), ("live view, one client on every channel", True, True)]:
                print(json.dumps({"case": name, "round": r, "pace": a.pace, **run(a.ticks, live, cl, tmp, a.pace)}), flush=True)


if __name__ == "__main__":
    main()
