"""Hardening (issue 8): no request, upload or message can kill, poison or bloat the server. Every
case here killed, poisoned or bloated the server before the fix; each now gets a clear 4xx and the
server keeps serving. Cases shared with the soak script live in hostile.py."""

import asyncio
import json
import os
import socket
import sqlite3
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402
import hostile  # noqa: E402
import websockets  # noqa: E402

TOKEN = "t0k"
AUTH = {"Authorization": "Bearer " + TOKEN}
TUS = {"Tus-Resumable": "1.0.0"}


def synth_scan(path, frames=12, seed=5):
    with open(harness.synth_scan(path, frames, seed), "rb") as f:
        return f.read()


def wait_scan(server, scan_id, timeout=60):
    return harness.wait_scan(server, scan_id, timeout, headers=AUTH)


class HardeningTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.tmp = harness.temp_dir("okrobot-hard-")
        cls.scan_bytes = synth_scan(os.path.join(cls.tmp, "home.r3d"))
        cls.server = harness.ServerProcess(overrides=["auth.tokens=[%s]" % TOKEN, "server.max_connections=64"]).start()

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()

    def assertAlive(self):
        self.assertIsNone(self.server.proc.poll(), "the server died:\n" + self.server.log())
        self.assertEqual(self.server.request("GET", "/healthz").status, 200)

    def assertProblem(self, answer, status, field=None):
        self.assertEqual(hostile.status_of(answer), status, answer[:400])
        body = json.loads(hostile.body_of(answer))  # valid JSON even when the input was not UTF-8
        self.assertEqual(body["status"], status)
        if field is not None:
            self.assertEqual(body.get("field"), field, body)
        return body

    def test_invalid_utf8_anywhere_is_a_400_not_a_crash(self):
        statuses, answers = hostile.invalid_utf8_requests(self.server, TOKEN, self.scan_bytes)
        self.assertProblem(answers[0], 400, "path")   # /api/v1/%ff, no token needed
        self.assertProblem(answers[1], 400, "path")   # /%ff.png
        self.assertProblem(answers[2], 400, "X-Request-Id")
        self.assertProblem(answers[3], 400, "path")   # WebSocket upgrade to /%ff
        self.assertProblem(answers[4], 400, "state")
        self.assertProblem(answers[5], 400, "page_token")
        self.assertProblem(answers[6], 400, "path")
        self.assertProblem(answers[7], 400, "Upload-Length")
        body = self.assertProblem(answers[8], 400, "body")
        self.assertIn("not valid JSON", body["detail"])
        self.assertAlive()

    def test_invalid_utf8_names_are_refused_and_leave_nothing(self):
        before = set(os.listdir(os.path.join(self.server.data_dir, "uploads")))
        statuses, answers = hostile.invalid_utf8_names(self.server, TOKEN, self.scan_bytes)
        self.assertProblem(answers[0], 400, "name")
        self.assertProblem(answers[1], 400, "Upload-Metadata")
        self.assertEqual(set(os.listdir(os.path.join(self.server.data_dir, "uploads"))), before)
        self.assertEqual(self.server.request("GET", "/api/v1/scans", headers=AUTH).status, 200)
        self.assertAlive()

    def test_malformed_http_gets_400(self):
        statuses, answers = hostile.malformed_http(self.server, TOKEN, self.scan_bytes)
        for i in range(4):
            self.assertProblem(answers[i], 400)                   # request line, version, Content-Length
        self.assertProblem(answers[4], 400, "Host")
        self.assertProblem(answers[5], 400, "Host")
        self.assertProblem(answers[6], 400, "path")               # /index.html%00.png
        for i in (7, 8, 9):
            self.assertProblem(answers[i], 400, "page_size")
        self.assertProblem(answers[10], 400, "page_token")
        self.assertAlive()

    def test_hostile_json_bodies_get_4xx_problems(self):
        statuses, answers = hostile.hostile_json_bodies(self.server, TOKEN, self.scan_bytes)
        for status, answer in zip(statuses, answers):
            self.assertTrue(400 <= status < 500, answer[:400])
            body = json.loads(hostile.body_of(answer))
            self.assertTrue(body.get("code") and body.get("detail"), body)
        self.assertEqual(self.server.request("GET", "/healthz").status, 200)

    def test_expect_continue_is_decided_first(self):
        statuses, answers = hostile.expect_continue_refused(self.server, TOKEN, self.scan_bytes)
        self.assertEqual(statuses, [413], answers[0][:200])

    def test_hostile_scans_become_invalid_and_the_server_lives(self):
        ids = []
        for data in hostile.hostile_scans(self.server, TOKEN, self.scan_bytes)[1]:
            answer = hostile.post_scan(self.server, TOKEN, data)
            self.assertEqual(hostile.status_of(answer), 201, answer[:300])
            ids.append(json.loads(hostile.body_of(answer))["id"])
        rows = [wait_scan(self.server, i) for i in ids]
        self.assertEqual([r["state"] for r in rows], ["invalid"] * 4, rows)
        self.assertIn("deeper than", rows[0]["error"])
        self.assertIn("over the limit", rows[1]["error"])
        self.assertIn("pixels, over the limit", rows[2]["error"])
        self.assertIn("not valid JSON", rows[3]["error"])
        self.assertEqual(self.server.request("GET", "/api/v1/scans", headers=AUTH).status, 200)
        self.assertAlive()

    def test_websocket_messages_of_any_shape(self):
        async def run():
            async with websockets.connect(self.server.ws_url(), extra_headers=AUTH) as ws:
                json.loads(await ws.recv())  # hello
                for text in ['{"op":5}', '{"op":null}', '{"op":[1]}', '[1,2]', '"x"', '{"op":"subscribe","topics":5}',
                             '{"op":"subscribe","topics":["a"],"since":9223372036854775808}',
                             '{"op":"subscribe","topics":["a"],"since":{"a":"x"}}', "[" * 5000 + "]" * 5000,
                             '{"op":"\xff"}']:
                    await ws.send(text)
                    reply = json.loads(await asyncio.wait_for(ws.recv(), 10))
                    self.assertEqual(reply["op"], "error", (text[:40], reply))
                await ws.send('{"op":"ping"}')
                self.assertEqual(json.loads(await asyncio.wait_for(ws.recv(), 10))["op"], "pong")
        asyncio.run(run())
        self.assertAlive()

    def test_websocket_subscriptions_are_bounded_and_counted(self):
        async def run():
            async with websockets.connect(self.server.ws_url(), extra_headers=AUTH) as ws:
                json.loads(await ws.recv())
                await ws.send(json.dumps({"op": "subscribe", "topics": ["t%d" % i for i in range(64)]}))
                self.assertEqual(json.loads(await ws.recv())["op"], "subscribed")
                await ws.send(json.dumps({"op": "subscribe", "topics": ["one-more"]}))
                reply = json.loads(await ws.recv())
                self.assertEqual((reply["op"], reply["field"]), ("error", "topics"), reply)
                metrics = self.server.request("GET", "/metrics").body.decode()
                line = [l for l in metrics.splitlines() if l.startswith("okrobot_open_connections ")][0]
                self.assertGreaterEqual(int(line.split()[1]), 1)  # the WebSocket itself counts
        asyncio.run(run())

        # Many short-lived connections, each with fresh topic names: memory must come back.
        async def churn(rounds):
            for r in range(rounds):
                async with websockets.connect(self.server.ws_url(), extra_headers=AUTH) as ws:
                    await ws.recv()
                    await ws.send(json.dumps({"op": "subscribe", "topics": ["churn/%d/%d" % (r, i) for i in range(64)]}))
                    await ws.recv()
        asyncio.run(churn(20))
        before = harness.rss_kib(self.server.proc.pid)
        asyncio.run(churn(200))  # 12 800 distinct topics
        grown = harness.rss_kib(self.server.proc.pid) - before
        self.assertLess(grown, 8 * 1024, "RSS grew %d KiB over 12 800 subscribed topics" % grown)

    def test_metrics_labels_are_bounded(self):
        for i in range(300):
            hostile.raw(self.server, b"X" * 2000 + str(i).encode() + b" / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        metrics = self.server.request("GET", "/metrics").body
        self.assertLess(len(metrics), 200 * 1024, "metrics grew to %d bytes" % len(metrics))
        self.assertNotIn(b"XXXXXXXX", metrics)
        self.assertAlive()

    def test_connections_over_the_cap_get_503_without_growing_memory(self):
        before = harness.rss_kib(self.server.proc.pid)
        socks = []
        try:
            for _ in range(300):
                socks.append(socket.create_connection(("127.0.0.1", self.server.port)))
            time.sleep(0.5)
            grown = harness.rss_kib(self.server.proc.pid) - before
            # 64 sessions at most; 256 KiB each before the fix would be 16+ MiB for the sessions alone.
            self.assertLess(grown, 12 * 1024, "RSS grew %d KiB with 300 idle sockets" % grown)
            last = socks[-1]
            last.settimeout(5)
            self.assertEqual(hostile.status_of(last.recv(4096)), 503)
        finally:
            for s in socks:
                s.close()
        time.sleep(0.5)
        self.assertAlive()

    def start_patch(self, data):
        """Create an upload and start a PATCH of all of `data` that has sent only 1000 bytes."""
        r = self.server.request("POST", "/api/v1/uploads", headers=dict(AUTH, **TUS, **{"Upload-Length": str(len(data))}))
        self.assertEqual(r.status, 201, r)
        location = r.headers["location"]
        head = ("PATCH %s HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\nTus-Resumable: 1.0.0\r\n"
                "Upload-Offset: 0\r\nContent-Type: application/offset+octet-stream\r\nContent-Length: %d\r\n\r\n"
                % (location, TOKEN, len(data))).encode()
        a = socket.create_connection(("127.0.0.1", self.server.port), timeout=10)
        a.sendall(head + data[:1000])
        time.sleep(0.3)
        return location, head, a

    def scanIds(self):
        return {s["id"] for s in self.server.request("GET", "/api/v1/scans", headers=AUTH).json()["scans"]}

    def assertNoTrace(self, location, scans_before):
        upload_id = location.rsplit("/", 1)[1]
        self.assertFalse([f for f in os.listdir(os.path.join(self.server.data_dir, "uploads")) if upload_id in f])
        self.assertEqual(self.scanIds(), scans_before)  # the ended PATCH registered no scan

    def test_a_second_patch_is_refused_and_ends_the_first(self):
        data = self.scan_bytes
        location, head, a = self.start_patch(data)
        try:
            # B: the same PATCH while A holds the upload. The answer comes from the headers alone
            # (the body is never read), so send only those.
            b = hostile.raw(self.server, head, timeout=5, read_all=False)
            self.assertProblem(b, 409, "id")
            # A was ended at once, without sending another byte: it gets a 409, never a 204.
            a.settimeout(5)
            self.assertProblem(a.recv(65536), 409, "id")
        finally:
            a.close()
        # The upload is intact at what A wrote; a client resumes it from HEAD's offset.
        offset = int(self.server.request("HEAD", location, headers=dict(AUTH, **TUS)).headers["upload-offset"])
        self.assertLessEqual(offset, 1000)
        r = self.server.request("PATCH", location, body=data[offset:], headers=dict(
            AUTH, **TUS, **{"Upload-Offset": str(offset), "Content-Type": "application/offset+octet-stream"}))
        self.assertEqual(r.status, 204, r)
        self.assertEqual(wait_scan(self.server, r.headers["x-scan-id"])["state"], "ready")
        self.assertAlive()

    def test_delete_ends_a_running_patch(self):
        data = self.scan_bytes
        scans_before = self.scanIds()
        location, head, a = self.start_patch(data)
        try:
            d = self.server.request("DELETE", location, headers=dict(AUTH, **TUS))
            self.assertEqual(d.status, 204, d)
            a.settimeout(5)
            self.assertProblem(a.recv(65536), 409, "id")
        finally:
            a.close()
        self.assertEqual(self.server.request("GET", location, headers=dict(AUTH, **TUS)).status, 404)
        self.assertNoTrace(location, scans_before)
        self.assertAlive()

    def test_robot_stop_without_a_robot_is_503(self):
        r = self.server.request("POST", "/api/v1/robot/stop", headers=AUTH)
        self.assertEqual(r.status, 503, r)
        self.assertEqual(r.json()["field"], "robot.link")


class QuarantineTest(unittest.TestCase):
    """A scan whose indexing the process did not survive is retried once, then marked invalid."""

    def test_interrupted_indexing_is_retried_once_then_quarantined(self):
        harness.require_binary(self)
        tmp = harness.temp_dir("okrobot-quar-")
        data = synth_scan(os.path.join(tmp, "home.r3d"), frames=8, seed=6)
        server = harness.ServerProcess()
        try:
            server.start()
            ids = []
            for _ in range(2):
                r = server.request("POST", "/api/v1/scans?name=q.r3d", body=data)
                ids.append(r.json()["id"])
                wait_scan(server, ids[-1])
            server.stop()
            # As a crash would leave them: still `indexing`, after one attempt and after two.
            db = sqlite3.connect(os.path.join(server.data_dir, "okrobot.db"))
            db.execute("UPDATE scans SET state='indexing', info='{\"index_attempts\":1}' WHERE id=?", (ids[0],))
            db.execute("UPDATE scans SET state='indexing', info='{\"index_attempts\":2}' WHERE id=?", (ids[1],))
            db.commit()
            db.close()
            server.start()
            first, second = wait_scan(server, ids[0]), wait_scan(server, ids[1])
            self.assertEqual(first["state"], "ready", first)
            self.assertEqual(second["state"], "invalid", second)
            self.assertIn("processing interrupted", second["error"])
        finally:
            server.cleanup()


if __name__ == "__main__":
    harness.main()
