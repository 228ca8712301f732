#!/usr/bin/env python3
"""Load benchmark (issue 9): /healthz latency and throughput of `okrobot serve`, idle and while two
large tus uploads stream in 8 MiB PATCHes and 50 WebSocket clients receive events, against nginx
(one worker, `return 200`) measured the same way in the same run, with the same background load.
Also authenticated list routes. Needs wrk; nginx is optional (skipped when absent).

usage: /usr/bin/python3 tests/bench/load_bench.py [--upload-mib 1024] [--seconds 5] [--set key=value]...
prints one JSON object (and a table) with p50/p99 in ms and req/s for each measurement."""

import argparse
import asyncio
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
import http.client

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "../integration"))
import harness  # noqa: E402
import websockets  # noqa: E402

TOKEN = "t0k"


def wrk(url, seconds, auth=False):
    args = ["wrk", "-t1", "-c16", "-d%ds" % seconds, "--latency", url]
    if auth:
        args[1:1] = ["-H", "Authorization: Bearer " + TOKEN]
    out = subprocess.run(args, capture_output=True, text=True, check=True).stdout

    def ms(label):
        m = re.search(r"^\s*%s\s+([\d.]+)(us|ms|s)\b" % label, out, re.M)
        if not m:
            return None
        v = float(m.group(1))
        return {"us": v / 1000, "ms": v, "s": v * 1000}[m.group(2)]
    rps = float(re.search(r"Requests/sec:\s+([\d.]+)", out).group(1))
    non2xx = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
    return {"rps": round(rps), "p50_ms": ms("50%"), "p99_ms": ms("99%"), "non2xx": int(non2xx.group(1)) if non2xx else 0}


def start_nginx(tmp):
    if not shutil.which("nginx") and not os.path.exists("/usr/sbin/nginx"):
        return None, None
    nginx = shutil.which("nginx") or "/usr/sbin/nginx"
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    conf = os.path.join(tmp, "nginx.conf")
    with open(conf, "w") as f:
        f.write("worker_processes 1; daemon off; pid %s/nginx.pid; error_log %s/error.log;\n"
                "events { worker_connections 1024; }\n"
                "http { access_log off; server { listen 127.0.0.1:%d; location / { return 200 '{\"status\":\"ok\"}'; } } }\n"
                % (tmp, tmp, port))
    proc = subprocess.Popen([nginx, "-c", conf, "-p", tmp], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.5)
    return proc, port


class Background:
    """Two uploads streaming 8 MiB PATCHes in a loop, 50 WebSocket clients, and a publisher."""

    def __init__(self, server, upload_mib):
        self.server = server
        self.upload_bytes = upload_mib << 20
        self.stop = threading.Event()
        self.received = 0
        self.uploaded = 0
        self.threads = []

    def upload_loop(self):
        chunk = os.urandom(8 << 20)
        while not self.stop.is_set():
            conn = http.client.HTTPConnection("127.0.0.1", self.server.port, timeout=60)
            conn.request("POST", "/api/v1/uploads", headers={"Authorization": "Bearer " + TOKEN, "Tus-Resumable": "1.0.0",
                                                             "Upload-Length": str(self.upload_bytes)})
            r = conn.getresponse()
            r.read()
            location = r.getheader("Location")
            offset = 0
            while offset < self.upload_bytes and not self.stop.is_set():
                n = min(len(chunk), self.upload_bytes - offset)
                conn.request("PATCH", location, body=chunk[:n],
                             headers={"Authorization": "Bearer " + TOKEN, "Tus-Resumable": "1.0.0",
                                      "Upload-Offset": str(offset), "Content-Type": "application/offset+octet-stream"})
                r = conn.getresponse()
                r.read()
                if r.status != 204:
                    break
                offset += n
                self.uploaded += n
            conn.request("DELETE", location, headers={"Authorization": "Bearer " + TOKEN, "Tus-Resumable": "1.0.0"})
            conn.getresponse().read()
            conn.close()

    def publisher(self):
        conn = http.client.HTTPConnection("127.0.0.1", self.server.port, timeout=30)
        while not self.stop.is_set():
            conn.request("POST", "/api/v1/debug/publish", body=json.dumps({"topic": "bench", "repeat": 20, "pad_bytes": 512}),
                         headers={"Authorization": "Bearer " + TOKEN, "Content-Type": "application/json"})
            conn.getresponse().read()
            time.sleep(0.05)

    def ws_clients(self):
        async def client():
            async with websockets.connect(self.server.ws_url(), extra_headers={"Authorization": "Bearer " + TOKEN}) as ws:
                await ws.recv()
                await ws.send(json.dumps({"op": "subscribe", "topics": ["bench", "scans"]}))
                while not self.stop.is_set():
                    try:
                        await asyncio.wait_for(ws.recv(), 0.5)
                        self.received += 1
                    except asyncio.TimeoutError:
                        pass

        async def run():
            await asyncio.gather(*[client() for _ in range(50)])
        asyncio.run(run())

    def __enter__(self):
        for target in (self.upload_loop, self.upload_loop, self.publisher, self.ws_clients):
            t = threading.Thread(target=target, daemon=True)
            t.start()
            self.threads.append(t)
        time.sleep(2)
        return self

    def __exit__(self, *exc):
        self.stop.set()
        for t in self.threads:
            t.join(30)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--upload-mib", type=int, default=1024)
    parser.add_argument("--seconds", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], help="extra okrobot --set key=value")
    args = parser.parse_args()
    tmp = harness.temp_dir("okrobot-load-")
    server = harness.ServerProcess(overrides=["auth.tokens=[%s]" % TOKEN, "server.debug_routes=true",
                                              "uploads.max_bytes=%d" % ((args.upload_mib + 1) << 20)] + args.set).start()
    nginx, nginx_port = start_nginx(tmp)
    results = {"cores": os.cpu_count()}
    try:
        base = "http://127.0.0.1:%d" % server.port
        results["okrobot_idle"] = wrk(base + "/healthz", args.seconds)
        if nginx:
            results["nginx_idle"] = wrk("http://127.0.0.1:%d/" % nginx_port, args.seconds)
        results["jobs_auth_idle"] = wrk(base + "/api/v1/jobs", args.seconds, auth=True)
        results["robot_auth_idle"] = wrk(base + "/api/v1/robot", args.seconds, auth=True)
        with Background(server, args.upload_mib) as load:
            results["okrobot_loaded"] = wrk(base + "/healthz", args.seconds)
            if nginx:
                results["nginx_loaded"] = wrk("http://127.0.0.1:%d/" % nginx_port, args.seconds)
            results["background"] = {"uploaded_mib": round(load.uploaded / 2**20), "ws_events": load.received}
        i, l = results["okrobot_idle"], results["okrobot_loaded"]
        results["okrobot_loaded_over_idle_p99"] = round(l["p99_ms"] / i["p99_ms"], 2)
        if nginx:
            results["healthz_rps_vs_nginx"] = round(i["rps"] / results["nginx_idle"]["rps"], 2)
            results["nginx_loaded_over_idle_p99"] = round(results["nginx_loaded"]["p99_ms"] / results["nginx_idle"]["p99_ms"], 2)
        print(json.dumps(results, indent=1))
    finally:
        if nginx:
            nginx.terminate()
            nginx.wait()
        server.cleanup()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
