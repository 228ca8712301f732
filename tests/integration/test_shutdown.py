"""Ordered shutdown (issue 9): SIGTERM while scans are indexing on the engine pool, uploads are
streaming and events flow to WebSocket clients must end with exit code 0 and the "stopped" line:
no task publishes into a freed hub or uses a freed robot link. Run it against the ASan build too
(OKROBOT_BINARY=build-asan/bin/okrobot) to see use-after-free, not just exit codes."""

import asyncio
import json
import os
import signal
import subprocess
import sys
import threading
import time
import unittest
import http.client

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402
import websockets  # noqa: E402


class ShutdownTest(unittest.TestCase):
    def test_sigterm_under_load_exits_cleanly(self):
        harness.require_binary(self)
        tmp = harness.temp_dir("okrobot-stop-")
        path = os.path.join(tmp, "home.r3d")
        subprocess.run([harness.BINARY, "synth", "--seed", "7", "--frames", "120", "--out", path], check=True,
                       capture_output=True, timeout=300)
        data = open(path, "rb").read()
        server = harness.ServerProcess(overrides=["server.debug_routes=true", "engine.threads=2"])
        stop = threading.Event()
        try:
            server.start()
            for _ in range(6):  # several indexing tasks queued and running
                r = server.request("POST", "/api/v1/scans?name=s.r3d", body=data)
                self.assertEqual(r.status, 201, r)

            def publisher():
                conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
                while not stop.is_set():
                    try:
                        conn.request("POST", "/api/v1/debug/publish", body=json.dumps({"topic": "t", "repeat": 50}),
                                     headers={"Content-Type": "application/json"})
                        conn.getresponse().read()
                    except OSError:
                        return
            received = []

            async def client():
                try:
                    async with websockets.connect(server.ws_url()) as ws:
                        await ws.recv()
                        await ws.send(json.dumps({"op": "subscribe", "topics": ["t", "scans"]}))
                        while True:
                            received.append(await ws.recv())
                except Exception:  # closed by the shutdown: expected
                    return

            threads = [threading.Thread(target=publisher, daemon=True),
                       threading.Thread(target=lambda: asyncio.run(client()), daemon=True)]
            for t in threads:
                t.start()
            time.sleep(1.0)
            self.assertTrue(received, "no events reached the client before the shutdown")
            code = server.stop(sig=signal.SIGTERM, timeout=30)
            stop.set()
            log = server.log()
            self.assertEqual(code, 0, log)
            self.assertIn("stopped", log)
            self.assertNotIn("AddressSanitizer", log)
            self.assertNotIn("runtime error", log)
        finally:
            stop.set()
            server.cleanup()


if __name__ == "__main__":
    harness.main()
