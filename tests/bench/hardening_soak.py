#!/usr/bin/env python3
"""Hardening soak (issue 8): replay every hostile case (tests/integration/hostile.py), the
WebSocket cases, connection floods and the HTTP fuzz seeds against ONE `okrobot serve` for N rounds,
and report: crashes (target 0), 5xx answers (target 0), RSS growth between round 1 and the last
round (target < 32 MiB), and files left in uploads/ (target 0).

usage: /usr/bin/python3 tests/bench/hardening_soak.py [ROUNDS] [--corpus DIR]
       (OKROBOT_BINARY picks the binary; default build/bin/okrobot)"""

import asyncio
import json
import os
import socket
import subprocess
import sys
import time

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "../integration"))
import harness  # noqa: E402
import hostile  # noqa: E402
import websockets  # noqa: E402

TOKEN = "t0k"


async def ws_cases(server):
    messages = ['{"op":5}', '{"op":null}', '[' * 3000 + ']' * 3000, '{"op":"subscribe","topics":["x"],"since":-1}',
                '{"op":"subscribe","topics":["a"],"since":9223372036854775808}', '{"op":"\xff"}']
    for r in range(10):
        async with websockets.connect(server.ws_url(), extra_headers={"Authorization": "Bearer " + TOKEN}) as ws:
            await ws.recv()
            for m in messages:
                await ws.send(m)
                await ws.recv()
            await ws.send(json.dumps({"op": "subscribe", "topics": ["soak/%d/%d/%d" % (time.time_ns(), r, i)
                                                                    for i in range(64)]}))
            await ws.recv()


def flood(server, n=300):
    socks = []
    for _ in range(n):
        try:
            socks.append(socket.create_connection(("127.0.0.1", server.port), timeout=5))
        except OSError:
            break
    time.sleep(0.2)
    for s in socks:
        s.close()


def main():
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 2
    corpus = sys.argv[sys.argv.index("--corpus") + 1] if "--corpus" in sys.argv else None
    tmp = harness.temp_dir("okrobot-soak-")
    scan_path = os.path.join(tmp, "home.r3d")
    subprocess.run([harness.BINARY, "synth", "--seed", "5", "--frames", "12", "--out", scan_path], check=True,
                   capture_output=True)
    scan_bytes = open(scan_path, "rb").read()
    server = harness.ServerProcess(overrides=["auth.tokens=[%s]" % TOKEN, "server.max_connections=64"]).start()
    seeds = []
    if corpus and os.path.isdir(corpus):
        seeds = [open(os.path.join(corpus, f), "rb").read() for f in sorted(os.listdir(corpus))]
    statuses = {}
    rss = []
    crashed = False
    started = time.time()
    try:
        for r in range(rounds):
            for case in hostile.CASES:
                for status in case(server, TOKEN, scan_bytes)[0]:
                    statuses[status] = statuses.get(status, 0) + 1
            asyncio.run(ws_cases(server))
            flood(server)
            for seed in seeds:
                statuses_seed = hostile.status_of(hostile.raw(server, seed, timeout=5))
                statuses[statuses_seed] = statuses.get(statuses_seed, 0) + 1
            if server.proc.poll() is not None:
                crashed = True
                break
            time.sleep(1.0)  # let indexing of the round's scans finish
            rss.append(harness.rss_kib(server.proc.pid))
            print("round %d: RSS %.1f MiB, answers so far %s" % (r + 1, rss[-1] / 1024, dict(sorted(statuses.items()))))
        crashed = crashed or server.proc.poll() is not None
        left = [f for f in os.listdir(os.path.join(server.data_dir, "uploads")) if f.endswith(".part")]
        fivexx = sum(n for s, n in statuses.items() if s >= 500)
        growth = (rss[-1] - rss[0]) / 1024 if len(rss) >= 2 else 0.0
        print(json.dumps({"rounds": rounds, "seconds": round(time.time() - started, 1), "crashes": int(crashed),
                          "answers": {str(k): v for k, v in sorted(statuses.items())}, "5xx": fivexx,
                          "rss_first_mib": round(rss[0] / 1024, 1) if rss else None,
                          "rss_growth_mib": round(growth, 1), "part_files_left": len(left)}))
        ok = not crashed and fivexx == 0 and growth < 32 and not left
        return 0 if ok else 1
    finally:
        server.cleanup()


if __name__ == "__main__":
    sys.exit(main())
