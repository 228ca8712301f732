"""The server core through real sockets: health, auth, problem+json bodies, limits, metrics,
WebSocket subscribe/receive/resume (with Debian's `websockets`, a client we did not write), a slow
WebSocket client dropped while another keeps receiving, and kill -9 keeping acknowledged rows."""

import asyncio
import base64
import json
import os
import socket
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

import websockets  # noqa: E402

TOKEN = "t0k"


async def ws_collect(url, subscribe, count, headers=None, timeout=20, subprotocols=None):
    """Subscribe and return (ack, first `count` events)."""
    async with websockets.connect(url, extra_headers=headers or {}, max_size=None, subprotocols=subprotocols) as ws:
        hello = json.loads(await asyncio.wait_for(ws.recv(), timeout))
        assert hello["op"] == "hello", hello
        await ws.send(json.dumps(subscribe))
        ack = None
        events = []
        while len(events) < count:
            msg = json.loads(await asyncio.wait_for(ws.recv(), timeout))
            if msg["op"] == "subscribed":
                ack = msg
            elif msg["op"] == "event":
                events.append(msg)
            elif msg["op"] == "error":
                return msg, events
        return ack, events


class ServerCoreTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.server = harness.ServerProcess(overrides=["auth.tokens=[%s]" % TOKEN, "server.debug_routes=true",
                                                      "server.max_body_bytes=2048"]).start()

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()

    def assertProblem(self, reply, status, code):
        self.assertEqual(reply.status, status, reply)
        self.assertEqual(reply.headers["content-type"], "application/problem+json")
        body = reply.json()
        self.assertEqual(body["status"], status)
        self.assertEqual(body["code"], code)
        self.assertTrue(body["type"].endswith("/" + code))
        for key in ("title", "detail"):
            self.assertTrue(body[key], key)
        return body

    def test_server_json_names_the_real_port(self):
        with open(os.path.join(self.server.data_dir, "server.json")) as f:
            info = json.load(f)
        self.assertEqual(info["port"], self.server.port)
        self.assertNotEqual(info["port"], 0)

    def test_healthz_and_readyz(self):
        r = self.server.request("GET", "/healthz")
        self.assertEqual(r.status, 200)
        self.assertEqual(r.json()["status"], "ok")
        self.assertTrue(r.headers["x-request-id"])
        r = self.server.request("GET", "/readyz")
        self.assertEqual(r.status, 200, r)
        self.assertEqual(r.json()["status"], "ready")
        self.assertGreaterEqual(r.json()["store_schema"], 1)

    def test_request_id_is_echoed(self):
        r = self.server.request("GET", "/healthz", headers={"X-Request-Id": "abc-123"})
        self.assertEqual(r.headers["x-request-id"], "abc-123")

    def test_auth(self):
        body = self.assertProblem(self.server.request("GET", "/api/v1/jobs"), 401, "unauthorized")
        self.assertEqual(body["field"], "Authorization")
        self.assertProblem(self.server.request("GET", "/api/v1/jobs", token="wrong"), 401, "unauthorized")
        self.assertProblem(self.server.request("GET", "/api/v1/jobs", token=TOKEN + "x"), 401, "unauthorized")
        r = self.server.request("GET", "/api/v1/jobs", token=TOKEN)
        self.assertEqual(r.status, 200, r)
        self.assertEqual(r.json(), {"jobs": [], "next_page_token": ""})

    def test_not_found_and_method_not_allowed(self):
        body = self.assertProblem(self.server.request("GET", "/api/v1/nothing", token=TOKEN), 404, "not_found")
        self.assertIn("/api/v1/nothing", body["detail"])
        self.assertProblem(self.server.request("GET", "/api/v1/jobs/job_missing", token=TOKEN), 404, "not_found")
        r = self.server.request("DELETE", "/api/v1/jobs", token=TOKEN)
        self.assertProblem(r, 405, "method_not_allowed")
        self.assertIn("GET", r.headers["allow"])

    def test_body_limit_413_and_bad_json_400(self):
        r = self.server.request("POST", "/api/v1/jobs", body=b"x" * 5000, token=TOKEN,
                                headers={"Content-Type": "application/json"})
        self.assertProblem(r, 413, "payload_too_large")
        r = self.server.request("POST", "/api/v1/jobs", body=b"{not json", token=TOKEN,
                                headers={"Content-Type": "application/json"})
        self.assertProblem(r, 400, "invalid_argument")
        r = self.server.request("GET", "/api/v1/jobs?state=bogus", token=TOKEN)
        self.assertEqual(self.assertProblem(r, 400, "invalid_argument")["field"], "state")

    def test_jobs_creation_checks_the_map(self):
        # The jobs API itself is tested in test_jobs_api.py; here: an unknown map is a 404 naming it.
        r = self.server.request("POST", "/api/v1/jobs", body={"map_id": "m", "pick": "mug", "place": "sink"},
                                token=TOKEN)
        self.assertEqual(self.assertProblem(r, 404, "not_found")["field"], "map_id")

    def test_metrics(self):
        self.server.request("GET", "/healthz")
        r = self.server.request("GET", "/metrics")
        self.assertEqual(r.status, 200)
        text = r.body.decode()
        self.assertIn('okrobot_http_requests_total{route="/healthz",method="GET",status="200"}', text)
        self.assertIn("okrobot_http_request_duration_seconds_bucket", text)
        self.assertIn("okrobot_open_connections", text)
        self.assertIn("okrobot_websocket_clients", text)
        self.assertIn("okrobot_engine_queue_depth", text)
        self.assertIn('okrobot_jobs{state="queued"} 0', text)

    def test_static_index(self):
        r = self.server.request("GET", "/")
        self.assertEqual(r.status, 200)
        self.assertIn(b"okrobot", r.body)
        self.assertTrue(r.headers["content-type"].startswith("text/html"))
        self.assertEqual(self.server.request("GET", "/../../etc/passwd").status // 100, 4)

    def test_websocket_requires_token(self):
        async def run():
            with self.assertRaises(websockets.exceptions.InvalidStatusCode) as ctx:
                async with websockets.connect(self.server.ws_url()):
                    pass
            self.assertEqual(ctx.exception.status_code, 401)
        asyncio.run(run())

    def test_websocket_subscribe_receive_resume(self):
        auth = {"Authorization": "Bearer " + TOKEN}
        topic = "test/resume"

        async def run():
            async with websockets.connect(self.server.ws_url(), extra_headers=auth) as ws:
                self.assertEqual(json.loads(await ws.recv())["op"], "hello")
                await ws.send(json.dumps({"op": "subscribe", "topics": [topic]}))
                ack = json.loads(await ws.recv())
                self.assertEqual(ack["op"], "subscribed")
                base = ack["seq"][topic]
                r = self.server.request("POST", "/api/v1/debug/publish", token=TOKEN,
                                        body={"topic": topic, "repeat": 5, "data": {"n": 1}})
                self.assertEqual(r.status, 200, r)
                got = [json.loads(await asyncio.wait_for(ws.recv(), 10)) for _ in range(5)]
            self.assertEqual([m["seq"] for m in got], list(range(base + 1, base + 6)))
            self.assertTrue(all(m["topic"] == topic and m["op"] == "event" for m in got))
            self.assertEqual([m["data"]["i"] for m in got], list(range(5)))
            # Resume: a reconnecting client asks for everything after the third event.
            ack, events = await ws_collect(self.server.ws_url(), {"op": "subscribe", "topics": [topic],
                                                                  "since": base + 3}, 2, auth)
            self.assertEqual([e["seq"] for e in events], [base + 4, base + 5])
            # Token as a subprotocol (browsers cannot set headers on a WebSocket upgrade; see
            # test_ws_auth.py for tickets and the refused ?access_token=).
            ack, events = await ws_collect(self.server.ws_url(), {"op": "subscribe", "topics": [topic],
                                                                  "since": {topic: base}}, 5,
                                           subprotocols=["okrobot.v1", "bearer." + TOKEN])
            self.assertEqual(len(events), 5)
        asyncio.run(run())

    def test_websocket_bad_messages_get_errors(self):
        async def run():
            async with websockets.connect(self.server.ws_url(),
                                          extra_headers={"Authorization": "Bearer " + TOKEN}) as ws:
                await ws.recv()
                await ws.send("not json")
                self.assertEqual(json.loads(await ws.recv())["op"], "error")
                await ws.send(json.dumps({"op": "subscribe", "topics": ["Bad Topic!"]}))
                err = json.loads(await ws.recv())
                self.assertEqual((err["op"], err["field"]), ("error", "topics"))
                await ws.send(json.dumps({"op": "ping"}))
                self.assertEqual(json.loads(await ws.recv())["op"], "pong")
        asyncio.run(run())

    def test_slow_client_dropped_fast_client_keeps_receiving(self):
        topic = "test/flood"
        # A raw WebSocket client that subscribes and then never reads.
        slow = socket.create_connection(("127.0.0.1", self.server.port))
        slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        key = base64.b64encode(os.urandom(16)).decode()
        slow.sendall(("GET /api/v1/events HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                      "Sec-WebSocket-Key: %s\r\nSec-WebSocket-Version: 13\r\nAuthorization: Bearer %s\r\n\r\n"
                      % (key, TOKEN)).encode())
        head = b""
        while b"\r\n\r\n" not in head:
            head += slow.recv(1)
        self.assertIn(b" 101 ", head.split(b"\r\n")[0])
        payload = json.dumps({"op": "subscribe", "topics": [topic]}).encode()
        mask = os.urandom(4)
        frame = bytes([0x81, 0x80 | len(payload)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        slow.sendall(frame)
        time.sleep(0.3)
        batch, batches = 20, 40
        n = batch * batches

        async def fast_reader():
            async with websockets.connect(self.server.ws_url(), max_size=None,
                                          extra_headers={"Authorization": "Bearer " + TOKEN}) as ws:
                await ws.recv()
                await ws.send(json.dumps({"op": "subscribe", "topics": [topic]}))
                await ws.recv()
                loop = asyncio.get_running_loop()
                received = 0
                for _ in range(batches):
                    r = await loop.run_in_executor(None, lambda: self.server.request(
                        "POST", "/api/v1/debug/publish", token=TOKEN,
                        body={"topic": topic, "repeat": batch, "pad_bytes": 65536}, timeout=60))
                    self.assertEqual(r.status, 200, r)
                    target = received + batch
                    while received < target:
                        msg = json.loads(await asyncio.wait_for(ws.recv(), 30))
                        if msg["op"] == "event":
                            received += 1
                return received

        self.assertEqual(asyncio.run(fast_reader()), n)
        # The slow client was dropped: its stream ends (close frame 1008 or reset) without reading all.
        slow.settimeout(15)
        data = b""
        try:
            while True:
                chunk = slow.recv(1 << 20)
                if not chunk:
                    break
                data += chunk
        except (ConnectionResetError, socket.timeout) as e:
            if isinstance(e, socket.timeout):
                self.fail("slow client was not dropped")
        self.assertLess(len(data), n * 65536, "slow client received everything: it was not dropped")
        self.assertIn("closing with 1008", self.server.log())

    def test_openapi_lists_every_route(self):
        import yaml
        with open(os.path.join(harness.SOURCE_DIR, "api/openapi.yaml")) as f:
            spec = yaml.safe_load(f)
        routes = self.server.request("GET", "/api/v1", token=TOKEN).json()["routes"]
        self.assertGreater(len(routes), 10)
        for route in routes:
            method, path = route.split(" ", 1)
            self.assertIn(path, spec["paths"], route)
            self.assertIn(method.lower(), spec["paths"][path], route)

    def test_config_errors_name_the_key(self):
        import subprocess
        for args, key in [(["--set", "server.bogus=1"], "server.bogus"),
                          (["--set", "server.max_connections=0"], "server.max_connections"),
                          (["--set", "log.format=xml"], "log.format"),
                          (["--listen", "0.0.0.0:0"], "auth.tokens")]:
            p = subprocess.run([harness.BINARY, "serve", "--data", self.server.data_dir + "/x"] + args,
                               capture_output=True, text=True, timeout=20)
            self.assertNotEqual(p.returncode, 0, args)
            self.assertIn(key, p.stderr, args)


class DurabilityTest(unittest.TestCase):
    def test_kill9_then_restart_keeps_rows(self):
        harness.require_binary(self)
        server = harness.ServerProcess(overrides=["server.debug_routes=true"])
        try:
            server.start()
            r = server.request("POST", "/api/v1/debug/publish", body={"topic": "test/durable", "repeat": 20})
            self.assertEqual(r.status, 200)
            last = r.json()["last_seq"]
            server.kill9()
            server.start()
            ack, events = asyncio.run(ws_collect(server.ws_url(), {"op": "subscribe", "topics": ["test/durable"],
                                                                   "since": 0}, 20))
            self.assertEqual([e["seq"] for e in events], list(range(1, last + 1)))
            self.assertEqual(ack["seq"]["test/durable"], last)
            # seq continues after the restart
            r = server.request("POST", "/api/v1/debug/publish", body={"topic": "test/durable"})
            self.assertEqual(r.json()["last_seq"], last + 1)
        finally:
            server.cleanup()

    def test_sigterm_is_graceful(self):
        harness.require_binary(self)
        with harness.ServerProcess() as server:
            self.assertEqual(server.stop(), 0)
            self.assertIn("stopped", server.log())


if __name__ == "__main__":
    harness.main()
