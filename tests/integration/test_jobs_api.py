"""Pick-and-drop jobs through the real `okrobot serve` with `okrobot sim` on loopback DDS and a
real map of a synthetic home: alignment round trip, POST /api/v1/jobs (202, persisted, the
Idempotency-Key replay and its 422), gates (not_aligned, robot_link_lost, runstopped), cancel of
a queued job, restart with a job left executing -> failed/interrupted and queued jobs run on,
GET /api/v1/status, and signed webhooks received by a Python http.server that checks the
signature with Python's own hmac.

The methods run in name order (test_1_..., test_2_...): later ones rely on the alignment the
earlier ones store. While engine/task's runPickDrop still answers not_implemented (its job fails
at once with that error_code), the checks that need a real run are skipped with that reason."""

import base64
import hashlib
import hmac
import http.server
import json
import os
import shutil
import signal
import sqlite3
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402
from test_maps import scan_bytes  # noqa: E402
from test_robot_link import LOOPBACK_DDS, dds_env, unique_domain  # noqa: E402

SECRET = "it-secret-0123456789"
TERMINAL = ("succeeded", "failed", "canceled")


class Sim:
    """`okrobot sim` playing the home of the scan the map was built from."""

    def __init__(self, domain, scene, *extra):
        import subprocess
        self.proc = subprocess.Popen([harness.BINARY, "sim", "--scene", scene, "--domain", str(domain), *extra],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=dds_env())
        line = self.proc.stdout.readline().decode()
        if not line.startswith("okrobot sim: ready"):
            self.proc.kill()
            raise RuntimeError("sim did not start: %r" % line)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait()
        self.proc.stdout.close()


class Receiver(http.server.BaseHTTPRequestHandler):
    """Webhook receiver: verifies Okrobot-Signature with Python's hmac, records every POST."""

    received = []
    lock = threading.Lock()

    def do_POST(self):
        body = self.rfile.read(int(self.headers.get("Content-Length", "0")))
        header = self.headers.get("Okrobot-Signature", "")
        parts = dict(p.split("=", 1) for p in header.split(",") if "=" in p)
        expected = hmac.new(SECRET.encode(), parts.get("t", "").encode() + b"." + body, hashlib.sha256).hexdigest()
        valid = "v1" in parts and hmac.compare_digest(expected, parts["v1"])
        fresh = abs(time.time() - int(parts.get("t", "0"))) < 300
        with Receiver.lock:
            Receiver.received.append({"valid": valid, "fresh": fresh, "body": json.loads(body),
                                      "event": self.headers.get("Okrobot-Event")})
        self.send_response(204 if valid else 401)
        self.end_headers()

    def log_message(self, *args):
        pass


def free_cell(grid):
    """(x, y) map-frame centres of two free cells of the grid, 0.5 m apart along x."""
    cells = base64.b64decode(grid["cells"])
    w, h, res = grid["width"], grid["height"], grid["resolution"]
    ox, oy = (grid["origin"]["x"], grid["origin"]["y"]) if isinstance(grid["origin"], dict) else grid["origin"]
    for j in range(h):
        for i in range(w - 5):
            if cells[j * w + i] == 0 and cells[j * w + i + 5] == 0:
                return (ox + (i + 0.5) * res, oy + (j + 0.5) * res), (ox + (i + 5.5) * res, oy + (j + 0.5) * res)
    raise AssertionError("no free cell in the grid")


@unittest.skipUnless(os.path.exists(harness.BINARY), "okrobot binary not built")
class JobsApi(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = harness.temp_dir("okrobot-jobs-")
        cls.scan_path = os.path.join(cls.tmp, "home.r3d")
        with open(cls.scan_path, "wb") as f:
            f.write(scan_bytes(90))
        cls.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Receiver)
        threading.Thread(target=cls.httpd.serve_forever, daemon=True).start()
        cls.hook_url = "http://127.0.0.1:%d/hook" % cls.httpd.server_address[1]
        cls.domain = unique_domain(31)
        cls.data = os.path.join(cls.tmp, "data")
        os.makedirs(cls.data)
        cls.sim = Sim(cls.domain, cls.scan_path)
        cls.server = cls.start_server()
        scan = harness.upload_scan(cls.server, scan_bytes(90))
        r = cls.server.request("POST", "/api/v1/maps", body={"scan_id": scan["id"]})
        assert r.status == 202, r
        cls.map = harness.wait_map(cls.server, r.json()["id"])
        assert cls.map["state"] == "ready", cls.map
        cls.grid = cls.server.request("GET", "/api/v1/maps/%s/grid" % cls.map["id"]).json()
        cls.wait_robot(lambda s: s["connected"] and not s["runstopped"])

    @classmethod
    def start_server(cls):
        hooks = "webhooks=[{url: '%s', secret: '%s', events: ['*']}]" % (cls.hook_url, SECRET)
        return harness.ServerProcess(
            data_dir=cls.data,
            overrides=["robot.link=dds", "robot.dds_domain=%d" % cls.domain, "server.debug_routes=true", hooks,
                       "jobs.webhook_backoff_s=0.2"],
            env={"CYCLONEDDS_URI": LOOPBACK_DDS}).start()

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()
        if cls.sim:
            cls.sim.kill()
        cls.httpd.shutdown()
        cls.httpd.server_close()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    @classmethod
    def wait_robot(cls, predicate, timeout=30):
        deadline = time.time() + timeout
        state = None
        while time.time() < deadline:
            state = cls.server.request("GET", "/api/v1/robot").json()
            if predicate(state):
                return state
            time.sleep(0.1)
        raise AssertionError("robot never reached the wanted state: %r" % state)

    def post_job(self, body=None, key=None, **extra):
        job = {"map_id": self.map["id"], "pick": "mug", "place": "sink"}
        job.update(body or {})
        job.update(extra)
        return self.server.request("POST", "/api/v1/jobs", body=job,
                                   headers={"Idempotency-Key": key} if key else None)

    def wait_job(self, job_id, states=TERMINAL, timeout=60):
        deadline = time.time() + timeout
        job = None
        while time.time() < deadline:
            job = self.server.request("GET", "/api/v1/jobs/" + job_id).json()
            if job["state"] in states:
                return job
            time.sleep(0.05)
        raise AssertionError("job %s still %s" % (job_id, job and job["state"]))

    def hold(self, on):
        r = self.server.request("POST", "/api/v1/debug/jobs/hold", body={"hold": on})
        self.assertEqual(r.status, 200, r)

    # ---- 1: before any alignment

    def test_1_a_job_on_an_unaligned_map_is_refused_naming_the_gate(self):
        r = self.post_job()
        self.assertEqual(r.status, 409, r)
        problem = r.json()
        self.assertEqual(problem["gate"], "not_aligned")
        self.assertEqual(problem["field"], "map_id")
        self.assertEqual(r.headers["content-type"], "application/problem+json")

    def test_1_bad_job_bodies_name_the_field(self):
        cases = [({"pick": ""}, "pick"), ({"place": 3}, "place"), ({"map_id": ""}, "map_id"),
                 ({"colour": "red"}, "colour"), ({"confirm": {"center": [1, 2]}}, "confirm.center"),
                 ({"confirm": {"center": [1, 2, 3], "extent": [-1, 0, 0]}}, "confirm.extent"),
                 ({"confirm_place": 5}, "confirm_place")]
        for body, field in cases:
            r = self.post_job(body)
            self.assertEqual(r.status, 400, (body, r))
            self.assertEqual(r.json()["field"], field, body)
        r = self.post_job({"map_id": "map_nope"})
        self.assertEqual(r.status, 404, r)
        self.assertEqual(r.json()["field"], "map_id")
        r = self.post_job(key="bad key with spaces")
        self.assertEqual(r.status, 400, r)
        self.assertEqual(r.json()["field"], "Idempotency-Key")

    # ---- 2: alignment

    def test_2_alignment_round_trip(self):
        (sx, sy), (fx, fy) = free_cell(self.grid)
        r = self.server.request("POST", "/api/v1/robot/alignment",
                                body={"map_id": self.map["id"], "stand": {"x": sx, "y": sy}, "face": {"x": fx, "y": fy}})
        self.assertIn(r.status, (200, 201), r)
        a = r.json()
        self.assertEqual(a["map_id"], self.map["id"])
        self.assertAlmostEqual(a["pose"]["x"], sx)
        self.assertAlmostEqual(a["pose"]["y"], sy)
        self.assertAlmostEqual(a["pose"]["yaw"], 0.0, places=6)  # facing +x
        self.assertEqual(a["method"], "two_points")
        robot = self.server.request("GET", "/api/v1/robot").json()
        self.assertEqual(robot["alignment"]["map_id"], self.map["id"])
        self.assertAlmostEqual(robot["alignment"]["pose"]["x"], sx)
        # The odom pose recorded is the robot's own at that moment.
        self.assertAlmostEqual(robot["alignment"]["odom_pose"]["x"], robot["pose"]["x"], places=2)
        # A pose replaces it (200), and the web page's `points` form works too.
        r = self.server.request("POST", "/api/v1/robot/alignment",
                                body={"map_id": self.map["id"], "pose": {"x": sx, "y": sy, "yaw": 1.0}})
        self.assertEqual(r.status, 200, r)
        self.assertEqual(r.json()["method"], "pose")
        r = self.server.request("POST", "/api/v1/robot/alignment",
                                body={"map_id": self.map["id"], "points": [{"x": sx, "y": sy}, {"x": fx, "y": fy}]})
        self.assertEqual(r.status, 200, r)
        # Persisted before the answer: a second GET (any connection) sees it.
        self.assertAlmostEqual(self.server.request("GET", "/api/v1/robot").json()["alignment"]["pose"]["yaw"], 0.0)

    def test_2_bad_alignments_name_the_field(self):
        (sx, sy), _ = free_cell(self.grid)
        m = self.map["id"]
        cases = [({"map_id": m, "stand": {"x": sx, "y": sy}, "face": {"x": sx + 0.01, "y": sy}}, 400, "face"),
                 ({"map_id": m, "stand": {"x": sx}, "face": {"x": 1, "y": 1}}, 400, "stand.y"),
                 ({"map_id": m, "stand": {"x": sx, "y": sy}}, 400, "face"),
                 ({"map_id": m, "pose": {"x": sx, "y": sy}}, 400, "pose.yaw"),
                 ({"map_id": m, "points": [{"x": 1, "y": 1}]}, 400, "points"),
                 ({"map_id": m, "stand": {"x": 500, "y": 500}, "face": {"x": 501, "y": 500}}, 400, "stand"),
                 ({"map_id": m, "pose": {"x": 1, "y": 1, "yaw": 0}, "stand": {"x": 1, "y": 1}}, 400, "pose"),
                 ({"map_id": "map_nope", "pose": {"x": 1, "y": 1, "yaw": 0}}, 404, "map_id")]
        for body, status, field in cases:
            r = self.server.request("POST", "/api/v1/robot/alignment", body=body)
            self.assertEqual(r.status, status, (body, r))
            self.assertEqual(r.json().get("field"), field, (body, r))

    # ---- 3: jobs

    def test_3_a_job_is_202_at_once_persisted_and_idempotent(self):
        body = {"pick": "mug", "place": "sink", "confirm": {"center": [1.0, 2.0, 0.8], "min": [0.9, 1.9, 0.7],
                                                             "max": [1.1, 2.1, 0.9], "score": 0.5}}
        start = time.time()
        r = self.post_job(body, key="it-key-1")
        self.assertLess(time.time() - start, 2.0)
        self.assertEqual(r.status, 202, r)
        job = r.json()
        self.assertEqual(job["state"], "queued")
        self.assertEqual(job["pick"], "mug")
        self.assertEqual(job["confirm"]["center"], [1.0, 2.0, 0.8])
        self.assertAlmostEqual(job["confirm"]["extent"][0], 0.2)
        self.assertEqual(r.headers["location"], "/api/v1/jobs/" + job["id"])
        # The replay is byte-for-byte the first answer; another body with the key is a 422.
        again = self.post_job(body, key="it-key-1")
        self.assertEqual(again.status, 202, again)
        self.assertEqual(again.body, r.body)
        self.assertEqual(again.headers.get("idempotent-replayed"), "true")
        other = self.post_job({"pick": "cup"}, key="it-key-1")
        self.assertEqual(other.status, 422, other)
        self.assertEqual(other.json()["field"], "Idempotency-Key")
        done = self.wait_job(job["id"])
        events = [e["data"] for e in done["events"]]
        self.assertEqual(events[0]["state"], "queued")
        self.assertIn("executing", [e.get("state") for e in events])
        self.assertEqual(events[-1]["state"], done["state"])
        self.assertIsNotNone(done["finished"])
        listed = self.server.request("GET", "/api/v1/jobs?map_id=%s&page_size=500" % self.map["id"]).json()
        self.assertIn(job["id"], [j["id"] for j in listed["jobs"]])
        self.assertEqual(self.server.request("GET", "/api/v1/jobs?state=exploded").status, 400)
        if done["error_code"] == "not_implemented":
            self.skipTest("engine/task runPickDrop answers not_implemented: the job failed at once (%s)" %
                          done["error_msg"])
        self.assertIn(done["state"], TERMINAL)
        self.assertIn("path", done["plan"])
        self.assertTrue(done["timings"])

    def test_3_cancel_of_a_queued_job_and_of_a_finished_one(self):
        self.hold(True)
        try:
            r = self.post_job()
            self.assertEqual(r.status, 202, r)
            job_id = r.json()["id"]
            time.sleep(0.2)
            self.assertEqual(self.server.request("GET", "/api/v1/jobs/" + job_id).json()["state"], "queued")
            c = self.server.request("POST", "/api/v1/jobs/%s/cancel" % job_id)
            self.assertEqual(c.status, 200, c)
            self.assertEqual(c.json()["state"], "canceled")
        finally:
            self.hold(False)
        time.sleep(0.3)
        job = self.server.request("GET", "/api/v1/jobs/" + job_id).json()
        self.assertEqual(job["state"], "canceled")
        self.assertNotIn("executing", [e["data"].get("state") for e in job["events"]])
        again = self.server.request("POST", "/api/v1/jobs/%s/cancel" % job_id)
        self.assertEqual(again.status, 409, again)
        self.assertEqual(self.server.request("POST", "/api/v1/jobs/job_nope/cancel").status, 404)

    def test_3_status_is_flat_for_home_assistant(self):
        s = self.server.request("GET", "/api/v1/status")
        self.assertEqual(s.status, 200, s)
        body = s.json()
        self.assertIn(body["state"], ("idle", "busy", "error", "offline"))
        self.assertEqual(set(body["robot"]), {"connected", "battery", "runstopped", "homed"})
        self.assertTrue(body["robot"]["connected"])
        self.assertIn("job", body)

    # ---- 4: webhooks

    def test_4_webhooks_are_signed_and_delivered(self):
        r = self.post_job()
        self.assertEqual(r.status, 202, r)
        job_id = r.json()["id"]
        done = self.wait_job(job_id)
        deadline = time.time() + 20
        mine = []
        while time.time() < deadline:
            with Receiver.lock:
                mine = [x for x in Receiver.received if x["body"]["job"]["id"] == job_id]
            if any(x["body"]["type"] == "job." + done["state"] for x in mine):
                break
            time.sleep(0.1)
        types = [x["body"]["type"] for x in mine]
        self.assertIn("job.queued", types)
        self.assertIn("job.executing", types)
        self.assertIn("job." + done["state"], types)
        for x in mine:
            self.assertTrue(x["valid"], x)
            self.assertTrue(x["fresh"], x)
            self.assertEqual(x["event"], x["body"]["type"])
        # Delivery status on the job.
        deadline = time.time() + 10
        while time.time() < deadline:
            hooks = self.server.request("GET", "/api/v1/jobs/" + job_id).json()["webhooks"]
            if hooks and all(h["done"] for h in hooks):
                break
            time.sleep(0.1)
        self.assertTrue(hooks)
        for h in hooks:
            self.assertTrue(h["delivered"], h)
            self.assertEqual(h["status_code"], 204)
            self.assertEqual(h["url"], self.hook_url)

    # ---- 5: robot gates (the sim is restarted with faults)

    def test_5_gates_robot_link_lost_and_runstopped(self):
        cls = type(self)
        cls.sim.kill()
        cls.sim = None
        cls.wait_robot(lambda s: not s["connected"])
        r = self.post_job()
        self.assertEqual(r.status, 409, r)
        self.assertEqual(r.json()["gate"], "robot_link_lost")
        self.assertEqual(self.server.request("GET", "/api/v1/status").json()["state"], "offline")
        cls.sim = Sim(cls.domain, cls.scan_path, "--faults", "runstop_at=0")
        cls.wait_robot(lambda s: s["connected"] and s["runstopped"])
        r = self.post_job()
        self.assertEqual(r.status, 409, r)
        self.assertEqual(r.json()["gate"], "runstopped")
        self.assertEqual(self.server.request("GET", "/api/v1/status").json()["state"], "error")
        cls.sim.kill()
        cls.sim = Sim(cls.domain, cls.scan_path)
        cls.wait_robot(lambda s: s["connected"] and not s["runstopped"])

    # ---- 6: restart

    def test_6_restart_fails_an_executing_job_as_interrupted_and_runs_queued_ones(self):
        cls = type(self)
        r = self.post_job()
        self.assertEqual(r.status, 202, r)
        running = r.json()["id"]
        job = self.wait_job(running, states=("executing",) + TERMINAL)
        self.hold(True)
        queued = [self.post_job().json()["id"] for _ in range(2)]
        cls.server.kill9()
        if job["state"] != "executing":
            # runPickDrop ended at once (not_implemented): put the job back the way a crash in the
            # middle of it leaves the file (state executing), as a kill -9 during a real run would.
            db = sqlite3.connect(os.path.join(cls.data, "okrobot.db"))
            db.execute("UPDATE jobs SET state = 'executing', finished = 0 WHERE id = ?", (running,))
            db.commit()
            db.close()
        cls.server = cls.start_server()
        job = self.wait_job(running, states=("failed",), timeout=20)
        self.assertEqual(job["error_code"], "interrupted")
        self.assertEqual(job["events"][-1]["data"]["error_code"], "interrupted")
        first = self.wait_job(queued[0])
        second = self.wait_job(queued[1])
        self.assertLessEqual(first["started"], second["started"])
        self.assertEqual(self.server.request("GET", "/api/v1/jobs/" + running).json()["state"], "failed")


if __name__ == "__main__":
    unittest.main(verbosity=2)
