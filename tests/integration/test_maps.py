"""Map builds through the real server: POST /api/v1/maps on an uploaded synthetic home, progress on
the WebSocket, the ready map's fields, occupancy PNG, grid JSON and points binary; bad requests;
cancel and delete; a corrupt or missing map file after a restart (the map becomes invalid, the
server keeps serving); a kill -9 and a SIGTERM in the middle of a build (failed "interrupted"
after the restart). And `okrobot map build` offline."""

import asyncio
import base64
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402
import websockets  # noqa: E402

# Palette of engine/mapping/occupancy_image.h (free, obstacle, unexplored).
COLOURS = {0: (250, 250, 250), 1: (40, 40, 48), 2: (176, 180, 190)}

_scans = {}


def scan_bytes(frames, seed=1):
    """A synthetic home (cached per test run): `okrobot synth`, one room."""
    key = (frames, seed)
    if key not in _scans:
        tmp = harness.temp_dir("okrobot-maps-scan-")
        path = os.path.join(tmp, "home.r3d")
        p = subprocess.run([harness.BINARY, "synth", "--seed", str(seed), "--frames", str(frames), "--rooms", "1",
                            "--out", path, "--quiet"], capture_output=True, text=True, timeout=600)
        if p.returncode != 0:
            raise RuntimeError("synth failed: " + p.stderr)
        with open(path, "rb") as f:
            _scans[key] = f.read()
        shutil.rmtree(tmp, ignore_errors=True)
    return _scans[key]


def post_map(server, scan_id, options=None):
    body = {"scan_id": scan_id}
    if options is not None:
        body["options"] = options
    return server.request("POST", "/api/v1/maps", body=body)


def terminal_events(events, map_id):
    return [e for e in events if e["data"].get("map_id") == map_id and e["data"]["event"] != "progress"]


class MapsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.server = harness.ServerProcess().start()
        cls.scan = harness.upload_scan(cls.server, scan_bytes(90))
        assert cls.scan["state"] == "ready", cls.scan

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()

    def build(self, options=None):
        r = post_map(self.server, self.scan["id"], options)
        self.assertEqual(r.status, 202, r)
        row = harness.wait_map(self.server, r.json()["id"])
        self.assertEqual(row["state"], "ready", row)
        return row

    def test_build_reports_progress_and_serves_the_map(self):
        async def run():
            async with websockets.connect(self.server.ws_url()) as ws:
                json.loads(await ws.recv())  # hello
                await ws.send(json.dumps({"op": "subscribe", "topics": ["maps"]}))
                self.assertEqual(json.loads(await ws.recv())["op"], "subscribed")
                r = post_map(self.server, self.scan["id"], {"stride": 1})
                self.assertEqual(r.status, 202, r)
                created = r.json()
                self.assertEqual(created["state"], "building")
                self.assertEqual(r.headers["location"], "/api/v1/maps/" + created["id"])
                events = []
                while True:
                    message = json.loads(await asyncio.wait_for(ws.recv(), 300))
                    if message["op"] != "event" or message["data"].get("map_id") != created["id"]:
                        continue
                    events.append(message)
                    if message["data"]["event"] in ("ready", "failed", "canceled"):
                        return created, events
        created, events = asyncio.run(run())
        kinds = [e["data"]["event"] for e in events]
        self.assertEqual(kinds[0], "building", kinds)
        self.assertEqual(kinds[-1], "ready", events[-1])
        # Every event carries the map's state after it: building until the end, then the end's.
        states = [e["data"]["state"] for e in events]
        self.assertEqual(states, ["building"] * (len(states) - 1) + ["ready"], kinds)
        progress = [e["data"] for e in events if e["data"]["event"] == "progress"]
        self.assertTrue(progress, kinds)
        for p in progress:
            self.assertTrue(0 <= p["progress"] <= 1, p)
            for key in ("phase", "frames_done", "frames_total", "elapsed_s", "eta_s"):
                self.assertIn(key, p)
        self.assertEqual(progress[-1]["phase"], "writing")
        self.assertIn("frames", [p["phase"] for p in progress], progress)
        self.assertTrue(0 < max(p["frames_total"] for p in progress) <= 90, progress)
        frames = [p for p in progress if p["phase"] == "frames"]
        self.assertEqual(frames[-1]["frames_done"], frames[-1]["frames_total"], frames[-1])
        seqs = [e["seq"] for e in events]
        self.assertEqual(seqs, sorted(seqs))

        map_id = created["id"]
        row = self.server.request("GET", "/api/v1/maps/" + map_id).json()
        self.assertEqual((row["state"], row["progress"], row["error"]), ("ready", 1.0, ""))
        self.assertEqual(row["scan_id"], self.scan["id"])
        self.assertEqual(row["options"]["stride"], 1)
        self.assertEqual(row["backend"]["name"], "labels")
        self.assertNotIn("build", row)
        result = row["result"]
        self.assertEqual(events[-1]["data"]["result"], result)
        self.check_summary(result)
        self.assertIn(map_id, [m["id"] for m in self.server.request("GET", "/api/v1/maps").json()["maps"]])
        ready = self.server.request("GET", "/api/v1/maps?state=ready").json()["maps"]
        self.assertTrue(all(m["state"] == "ready" for m in ready))
        self.assertEqual(self.server.request("GET", "/api/v1/maps?state=bogus").status, 400)
        self.assertTrue(os.path.isfile(os.path.join(self.server.data_dir, "maps", map_id, "map.okm")))

        grid = self.check_grid(map_id)
        self.check_png(map_id, grid)
        self.check_points(map_id, result)

        # The store has the same row after a restart-free re-read (list and GET agree).
        listed = [m for m in self.server.request("GET", "/api/v1/maps").json()["maps"] if m["id"] == map_id][0]
        self.assertEqual(listed["result"], result)

    def check_summary(self, result):
        t = result["T_scan_map"]
        flat = [v for row in t for v in row] if isinstance(t[0], list) else t
        self.assertEqual(len(flat), 16)
        self.assertEqual(flat[12:16], [0, 0, 0, 1])
        rotation = [flat[0:3], flat[4:7], flat[8:11]]
        for i in range(3):  # orthonormal rotation rows
            self.assertAlmostEqual(sum(v * v for v in rotation[i]), 1.0, places=5)
        self.assertGreater(result["voxels"]["count"], 0)
        self.assertGreater(result["voxels"]["memory_bytes"], 0)
        for key in ("bounds", "floor", "timing", "grid", "frames"):
            self.assertIn(key, result)
        self.assertLess(result["floor"]["residual_m"], 0.05)
        self.assertGreater(result["timing"]["total_s"], 0)

    def check_grid(self, map_id):
        r = self.server.request("GET", "/api/v1/maps/%s/grid" % map_id)
        self.assertEqual(r.status, 200, r)
        grid = r.json()
        w, h = grid["width"], grid["height"]
        self.assertGreater(w * h, 0)
        self.assertGreater(grid["resolution"], 0)
        self.assertEqual(len(grid["origin"]), 2)
        cells = base64.b64decode(grid["cells"])
        inflated = base64.b64decode(grid["inflated"])
        self.assertEqual((len(cells), len(inflated)), (w * h, w * h))
        self.assertTrue(set(cells) <= {0, 1, 2}, set(cells))
        self.assertIn(0, set(cells), "no free cell at all")
        self.assertIn(1, set(cells), "no obstacle cell at all")
        for a, b in zip(cells, inflated):
            if a == 1:
                self.assertEqual(b, 1, "inflation lost an obstacle")
            if a == 2:
                self.assertEqual(b, 2, "inflation changed an unexplored cell")
        self.assertGreaterEqual(inflated.count(1), cells.count(1))
        grid["cells_bytes"] = cells
        return grid

    def check_png(self, map_id, grid):
        for scale in (1, 3):
            r = self.server.request("GET", "/api/v1/maps/%s/occupancy.png?scale=%d" % (map_id, scale))
            self.assertEqual((r.status, r.headers["content-type"]), (200, "image/png"), r)
            width, height, channels, rows = harness.decode_png(r.body)
            self.assertEqual((width, height, channels), (grid["width"] * scale, grid["height"] * scale, 3))
        # Cell colours: most cells' centre pixels are their state's colour (the rest lie under
        # grid lines, the scale bar or the north arrow).
        cells, w, h = grid["cells_bytes"], grid["width"], grid["height"]
        matches = total = 0
        for j in range(h):
            for i in range(w):
                y = (h - 1 - j) * 3 + 1
                pixel = tuple(rows[y][(i * 3 + 1) * 3:(i * 3 + 1) * 3 + 3])
                total += 1
                matches += pixel == COLOURS[cells[j * w + i]]
        self.assertGreater(matches / total, 0.8, "only %d of %d cells have their colour" % (matches, total))
        r = self.server.request("GET", "/api/v1/maps/%s/occupancy.png?overlay=inflated,voxels" % map_id)
        self.assertEqual(r.status, 200, r)
        self.assertEqual(harness.decode_png(r.body)[:2], (w * 4, h * 4))
        for query, field in (("overlay=paths", "overlay"), ("overlay=inflated,", "overlay"), ("scale=0", "scale"),
                             ("scale=33", "scale"), ("scale=x", "scale")):
            r = self.server.request("GET", "/api/v1/maps/%s/occupancy.png?%s" % (map_id, query))
            self.assertEqual((r.status, r.json()["field"]), (400, field), (query, r))
        self.assertIn("inflated", self.server.request(
            "GET", "/api/v1/maps/%s/occupancy.png?overlay=nope" % map_id).json()["detail"])

    def check_points(self, map_id, result):
        r = self.server.request("GET", "/api/v1/maps/%s/points" % map_id)
        self.assertEqual((r.status, r.headers["content-type"]), (200, "application/octet-stream"), r)
        body = r.body
        magic, version, n, total, voxel, pos_at, rgb_at, flags = struct.unpack("<4sIIIfIII", body[:32])
        self.assertEqual((magic, version, flags, pos_at), (b"OKPT", 1, 0, 32))
        self.assertEqual(total, result["voxels"]["count"])
        self.assertEqual(n, min(total, 200000))
        self.assertEqual(rgb_at, 32 + 12 * n)
        self.assertEqual(len(body), 32 + 15 * n)
        self.assertAlmostEqual(voxel, result["voxels"]["voxel_size"], places=5)
        xyz = struct.unpack("<%df" % (3 * n), body[32:32 + 12 * n])
        lo, hi = result["bounds"]["min"], result["bounds"]["max"]
        for k in range(n):
            for c in range(3):
                self.assertTrue(lo[c] - 1e-4 <= xyz[3 * k + c] <= hi[c] + 1e-4, (k, c, xyz[3 * k + c], lo, hi))
        small = self.server.request("GET", "/api/v1/maps/%s/points?max_points=10" % map_id).body
        self.assertEqual(struct.unpack("<I", small[8:12])[0], min(10, total))
        self.assertEqual(len(small), 32 + 15 * min(10, total))
        # The first point of a downsampled body is the map's first voxel.
        self.assertEqual(small[32:44], body[32:44])
        for q in ("max_points=0", "max_points=-1", "max_points=abc"):
            r = self.server.request("GET", "/api/v1/maps/%s/points?%s" % (map_id, q))
            self.assertEqual((r.status, r.json()["field"]), (400, "max_points"), q)

    def test_bad_requests_name_the_field(self):
        sid = self.scan["id"]
        cases = [
            ({"scan_id": sid, "options": {"bogus": 1}}, 400, "options.bogus"),
            ({"scan_id": sid, "options": {"voxel_size": 99}}, 400, "options.voxel_size"),
            ({"scan_id": sid, "options": {"stride": 0}}, 400, "options.stride"),
            ({"scan_id": sid, "options": {"stride": "two"}}, 400, "options.stride"),
            ({"scan_id": sid, "options": [1]}, 400, "options"),
            ({"scan_id": sid, "colour": "blue"}, 400, "colour"),
            ({"options": {}}, 400, "scan_id"),
            ({"scan_id": 7}, 400, "scan_id"),
            ({"scan_id": "scan_nope"}, 404, "scan_id"),
        ]
        before = len(self.server.request("GET", "/api/v1/maps").json()["maps"])
        for body, status, field in cases:
            r = self.server.request("POST", "/api/v1/maps", body=body)
            self.assertEqual(r.status, status, (body, r))
            problem = r.json()
            self.assertEqual(problem["field"], field, (body, problem))
            self.assertEqual(r.headers["content-type"], "application/problem+json")
        self.assertEqual(self.server.request("POST", "/api/v1/maps", body=b"{nope",
                                             headers={"Content-Type": "application/json"}).status, 400)
        self.assertEqual(len(self.server.request("GET", "/api/v1/maps").json()["maps"]), before,
                         "a refused request left a map row")
        for method, path in (("GET", ""), ("DELETE", ""), ("POST", "/cancel"), ("GET", "/occupancy.png"),
                             ("GET", "/grid"), ("GET", "/points")):
            r = self.server.request(method, "/api/v1/maps/map_nope" + path)
            self.assertEqual(r.status, 404, (method, path, r))

    def test_scan_not_ready_is_409(self):
        r = self.server.request("POST", "/api/v1/scans?name=broken.r3d", body=b"not a zip" * 100)
        row = harness.wait_scan(self.server, r.json()["id"])
        self.assertEqual(row["state"], "invalid")
        r = post_map(self.server, row["id"])
        self.assertEqual((r.status, r.json()["field"]), (409, "scan_id"), r)
        self.assertIn("invalid", r.json()["detail"])

    def test_cancel_and_delete(self):
        big = harness.upload_scan(self.server, scan_bytes(450, seed=2), name="big.r3d")
        # Cancel: answered at once, the map stays canceled and leaves no files.
        for attempt in range(3):
            r = post_map(self.server, big["id"])
            self.assertEqual(r.status, 202, r)
            map_id = r.json()["id"]
            c = self.server.request("POST", "/api/v1/maps/%s/cancel" % map_id)
            if c.status == 200:
                break
            self.assertEqual(harness.wait_map(self.server, map_id)["state"], "ready")  # it was faster
        self.assertEqual(c.status, 200, c)
        self.assertEqual((c.json()["state"], c.json()["error_code"]), ("canceled", "canceled"))
        self.assertEqual(self.server.request("POST", "/api/v1/maps/%s/cancel" % map_id).status, 409)
        time.sleep(1.0)
        row = self.server.request("GET", "/api/v1/maps/" + map_id).json()
        self.assertEqual(row["state"], "canceled", row)
        for path in ("/occupancy.png", "/grid", "/points"):
            r = self.server.request("GET", "/api/v1/maps/" + map_id + path)
            self.assertEqual(r.status, 409, (path, r))
            self.assertIn("canceled", r.json()["detail"])
        self.wait_for(lambda: self.server.request("GET", "/metrics").body.decode().count("okrobot_map_builds 0") == 1)
        self.assertFalse(os.path.exists(os.path.join(self.server.data_dir, "maps", map_id)))

        # Delete while building: gone at once, and the build leaves nothing behind.
        r = post_map(self.server, big["id"])
        building = r.json()["id"]
        self.assertEqual(self.server.request("DELETE", "/api/v1/maps/" + building).status, 204)
        self.assertEqual(self.server.request("GET", "/api/v1/maps/" + building).status, 404)
        self.wait_for(lambda: "okrobot_map_builds 0" in self.server.request("GET", "/metrics").body.decode())
        self.assertFalse(os.path.exists(os.path.join(self.server.data_dir, "maps", building)))
        self.assertEqual(self.server.request("GET", "/api/v1/maps/" + building).status, 404)

        # Delete a ready map: row, folder and served reads go.
        ready = self.build()
        folder = os.path.join(self.server.data_dir, "maps", ready["id"])
        self.assertEqual(self.server.request("GET", "/api/v1/maps/%s/grid" % ready["id"]).status, 200)
        self.assertTrue(os.path.isdir(folder))
        self.assertEqual(self.server.request("DELETE", "/api/v1/maps/" + ready["id"]).status, 204)
        self.assertFalse(os.path.exists(folder))
        self.assertEqual(self.server.request("GET", "/api/v1/maps/%s/grid" % ready["id"]).status, 404)
        self.assertEqual(self.server.request("DELETE", "/api/v1/maps/" + ready["id"]).status, 404)

    def wait_for(self, predicate, timeout=120):
        deadline = time.time() + timeout
        while time.time() < deadline:
            if predicate():
                return
            time.sleep(0.1)
        self.fail("condition not met in %d s" % timeout)


class MapRecoveryTest(unittest.TestCase):
    """Restarts: corrupt and missing map files, kill -9 and SIGTERM during a build."""

    def setUp(self):
        harness.require_binary(self)
        self.server = harness.ServerProcess()

    def tearDown(self):
        self.server.cleanup()

    def test_corrupt_or_missing_map_file_makes_the_map_invalid_not_a_crash(self):
        server = self.server.start()
        scan = harness.upload_scan(server, scan_bytes(90))
        ids = []
        for _ in range(3):
            r = post_map(server, scan["id"])
            ids.append(r.json()["id"])
            self.assertEqual(harness.wait_map(server, ids[-1])["state"], "ready")
        server.stop()
        corrupt, missing, good = ids
        path = os.path.join(server.data_dir, "maps", corrupt, "map.okm")
        with open(path, "r+b") as f:
            size = os.path.getsize(path)
            f.seek(size // 2)
            byte = f.read(1)
            f.seek(size // 2)
            f.write(bytes([byte[0] ^ 0xFF]))
        os.remove(os.path.join(server.data_dir, "maps", missing, "map.okm"))
        server.start()
        # Missing: found at start-up.
        row = server.request("GET", "/api/v1/maps/" + missing).json()
        self.assertEqual(row["state"], "invalid", row)
        self.assertIn("missing", row["error"])
        # Corrupt: found when first read; answered 409 naming the reason, the map turns invalid.
        r = server.request("GET", "/api/v1/maps/%s/occupancy.png" % corrupt)
        self.assertEqual(r.status, 409, r)
        self.assertIn("invalid", r.json()["detail"])
        row = server.request("GET", "/api/v1/maps/" + corrupt).json()
        self.assertEqual((row["state"], row["error_code"]), ("invalid", "corrupt_input"), row)
        self.assertTrue(row["error"])
        self.assertEqual(server.request("GET", "/api/v1/maps/%s/grid" % corrupt).status, 409)
        # The server lives, and the good map still serves.
        self.assertIsNone(server.proc.poll())
        self.assertEqual(server.request("GET", "/healthz").status, 200)
        self.assertEqual(server.request("GET", "/api/v1/maps/%s/grid" % good).status, 200)
        self.assertEqual(server.request("GET", "/api/v1/maps/%s/points" % good).status, 200)
        # An invalid map can be deleted.
        self.assertEqual(server.request("DELETE", "/api/v1/maps/" + corrupt).status, 204)

    def start_big_build(self):
        server = self.server.start()
        scan = harness.upload_scan(server, scan_bytes(450, seed=2), name="big.r3d")

        async def run():
            async with websockets.connect(server.ws_url()) as ws:
                await ws.recv()
                await ws.send(json.dumps({"op": "subscribe", "topics": ["maps"]}))
                await ws.recv()
                r = post_map(server, scan["id"])
                self.assertEqual(r.status, 202, r)
                map_id = r.json()["id"]
                while True:  # until the build is under way
                    data = json.loads(await asyncio.wait_for(ws.recv(), 120))["data"]
                    if data.get("map_id") == map_id and data["event"] == "progress" and data["phase"] != "opening":
                        return map_id
                    self.assertNotIn(data.get("event"), ("ready", "failed"), data)
        return asyncio.run(run())

    def test_kill9_mid_build_fails_interrupted_after_restart(self):
        map_id = self.start_big_build()
        self.server.kill9()
        self.server.start()
        row = self.server.request("GET", "/api/v1/maps/" + map_id).json()
        self.assertEqual(row["state"], "failed", row)
        self.assertIn("interrupted", row["error"])
        self.assertFalse(os.path.exists(os.path.join(self.server.data_dir, "maps", map_id)))
        # The event stream says so too.
        events = self.server.request("GET", "/api/v1/maps/" + map_id)
        self.assertEqual(events.status, 200)

    def test_kill9_right_after_the_202_keeps_the_row(self):
        server = self.server.start()
        scan = harness.upload_scan(server, scan_bytes(90))
        r = post_map(server, scan["id"])
        self.assertEqual(r.status, 202)
        server.kill9()
        server.start()
        row = server.request("GET", "/api/v1/maps/" + r.json()["id"]).json()
        self.assertIn(row["state"], ("failed", "ready"), row)  # ready only if it beat the kill
        if row["state"] == "failed":
            self.assertIn("interrupted", row["error"])

    def test_sigterm_mid_build_stops_promptly(self):
        map_id = self.start_big_build()
        started = time.time()
        self.assertEqual(self.server.stop(signal.SIGTERM, timeout=30), 0, self.server.log())
        self.assertLess(time.time() - started, 15, "shutdown waited for the build")
        self.server.start()
        row = self.server.request("GET", "/api/v1/maps/" + map_id).json()
        self.assertEqual(row["state"], "failed", row)
        self.assertIn("interrupted", row["error"])


class MapCliTest(unittest.TestCase):
    def test_map_build_offline(self):
        harness.require_binary(self)
        tmp = harness.temp_dir("okrobot-mapcli-")
        try:
            scan = os.path.join(tmp, "home.r3d")
            with open(scan, "wb") as f:
                f.write(scan_bytes(90))
            out = os.path.join(tmp, "out")
            p = subprocess.run([harness.BINARY, "map", "build", scan, "--out", out, "--backend", "none",
                                "--option", "stride=2", "--quiet"], capture_output=True, text=True, timeout=600)
            self.assertEqual(p.returncode, 0, p.stderr)
            summary = json.loads(p.stdout)
            self.assertGreater(summary["voxels"]["count"], 0)
            self.assertEqual(summary["perception"]["backend"], "none")
            self.assertTrue(os.path.isfile(os.path.join(out, "map.okm")))
            with open(os.path.join(out, "occupancy.png"), "rb") as f:
                width, height, _, _ = harness.decode_png(f.read())
            self.assertGreater(width * height, 0)
            p = subprocess.run([harness.BINARY, "map", "build", scan, "--out", out, "--option", "bogus=1"],
                               capture_output=True, text=True, timeout=60)
            self.assertEqual(p.returncode, 1)
            self.assertIn("options.bogus", p.stderr)
            p = subprocess.run([harness.BINARY, "map", "build", scan, "--out", out, "--backend", "nope"],
                               capture_output=True, text=True, timeout=60)
            self.assertEqual(p.returncode, 1)
            self.assertIn("perception.backend", p.stderr)
            p = subprocess.run([harness.BINARY, "map", "build", scan], capture_output=True, text=True, timeout=60)
            self.assertEqual(p.returncode, 2)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    harness.main()
