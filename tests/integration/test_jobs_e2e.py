"""Pick-and-drop jobs end to end with the real binaries: `okrobot synth` writes a home, `okrobot sim`
serves it as the robot on loopback DDS (faster than real time), `okrobot serve` takes the upload,
builds the map, gets the alignment a person would click, runs the job; the simulator's ground truth
(written at exit with --truth-out) confirms where the object ended up. Faults: a failed grasp, a
moved object, a dropped link, a cancel mid-navigation, kill -9 of the server mid-job."""
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
import unittest
import zipfile

sys.path.insert(0, os.path.dirname(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import harness  # noqa: E402
from sim_alignment import map_from_world, matmul, planar, pose_matrix  # noqa: E402
from test_robot_link import LOOPBACK_DDS, dds_env, unique_domain  # noqa: E402

SEED = 1
FRAMES = 900
SPEED = 10
TERMINAL = ("succeeded", "failed", "canceled")


class SimProcess:
    """`okrobot sim --scene SCAN` on `domain`, writing its ground truth at exit."""

    def __init__(self, scan, domain, truth, *extra):
        self.truth = truth
        self.proc = subprocess.Popen(
            [harness.BINARY, "sim", "--scene", scan, "--domain", str(domain), "--speed", str(SPEED),
             "--truth-out", truth, *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dds_env())
        line = self.proc.stdout.readline().decode()
        if not line.startswith("okrobot sim: ready"):
            self.proc.kill()
            raise RuntimeError("sim did not start: %r %s" % (line, self.proc.stderr.read().decode()))
        start = line.split("start=")[1].split()[0].split(",")
        self.start_world = tuple(float(v) for v in start)

    def stop(self):
        """Stop the sim and return its ground truth (objects, stats)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc.stdout.close()
        self.proc.stderr.close()
        with open(self.truth) as f:
            return json.load(f)


@unittest.skipUnless(os.path.exists(harness.BINARY), "okrobot binary not built")
class PickAndDrop(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = harness.temp_dir("okrobot-e2e-")
        cls.scan = harness.synth_scan(os.path.join(cls.tmp, "home.r3d"), frames=FRAMES, seed=SEED)
        with zipfile.ZipFile(cls.scan) as z:
            cls.scene = json.loads(z.read("okrobot/scene.json"))
            cls.tasks = json.loads(z.read("okrobot/tasks.json"))["tasks"]
        cls.domain = unique_domain(31)
        cls.data = os.path.join(cls.tmp, "data")
        os.makedirs(cls.data)
        cls.server = cls.start_server()
        row = harness.upload_scan(cls.server, open(cls.scan, "rb").read())
        r = cls.server.request("POST", "/api/v1/maps", {"scan_id": row["id"]})
        assert r.status == 202, r
        cls.map = harness.wait_map(cls.server, r.json()["id"], timeout=600)
        assert cls.map["state"] == "ready", cls.map
        cls.T_map_world = map_from_world(cls.scene, cls.map)
        # A plain pick and a plain place: the first task whose queries name one object each.
        plain = [t for t in cls.tasks if t["pick"]["kind"] == "plain" and t["place"]["kind"] == "plain"]
        cls.task = (plain or cls.tasks)[0]

    @classmethod
    def start_server(cls):
        server = harness.ServerProcess(data_dir=cls.data, overrides=[
            "robot.link=dds", "robot.dds_domain=%d" % cls.domain], env={"CYCLONEDDS_URI": LOOPBACK_DDS})
        return server.start()

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()
        import shutil
        shutil.rmtree(cls.tmp, ignore_errors=True)

    # ---- helpers
    def sim(self, *faults):
        truth = os.path.join(self.tmp, "truth-%d.json" % random.randrange(1 << 30))
        extra = ["--faults", ",".join(faults)] if faults else []
        sim = SimProcess(self.scan, self.domain, truth, *extra)
        self.wait_connected()
        return sim

    def wait_connected(self, timeout=30):
        """Until the server sees the new simulator: connected and homed (the job's gate: the homed
        flag can come a moment after the first joint states), and its odometry (which starts at
        zero) replacing the last simulator's, so the alignment records the new robot's pose."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            r = self.server.request("GET", "/api/v1/robot")
            if r.status == 200 and r.json().get("connected") and r.json().get("homed"):
                pose = r.json().get("pose") or {}
                if abs(pose.get("x", 1)) + abs(pose.get("y", 1)) < 0.05:
                    return
            time.sleep(0.1)
        self.fail("the server never saw the new simulated robot at its start: %r" % r.json())

    def align(self, sim, error_m=0.15, error_deg=5.0):
        """Tell the server where the robot stands, off as a person's click would be."""
        x, y, yaw = sim.start_world
        mx, my, myaw = planar(matmul(self.T_map_world, pose_matrix(x, y, yaw)))
        rng = random.Random(7)
        a = rng.uniform(-math.pi, math.pi)
        pose = {"x": mx + error_m * math.cos(a), "y": my + error_m * math.sin(a),
                "yaw": myaw + math.radians(error_deg)}
        r = self.server.request("POST", "/api/v1/robot/alignment", {"map_id": self.map["id"], "pose": pose})
        self.assertIn(r.status, (200, 201), r)

    def submit(self, **extra):
        body = {"map_id": self.map["id"], "pick": self.task["pick"]["text"], "place": self.task["place"]["text"]}
        body.update(extra)
        r = self.server.request("POST", "/api/v1/jobs", body)
        self.assertEqual(r.status, 202, r)
        return r.json()

    def run_until_phase(self, faults, phases, fired=None):
        """Runs a job on a fresh simulator with `faults`, again (up to four tries) when it failed
        before any of `phases`, where the fault under test matters (localisation refused, say), or
        when `fired(truth)` says the simulator never triggered the fault (a grasp aborted before
        the gripper closed)."""
        tries = 4
        for attempt in range(tries):
            sim = self.sim(*faults)
            try:
                self.align(sim)
                done = self.wait_job(self.submit()["id"])
            finally:
                truth = sim.stop()
            reached = {t.get("phase") for t in done.get("timings", [])} | {done.get("phase")}
            mattered = done["state"] == "succeeded" or reached & set(phases)
            if (mattered and (fired is None or fired(truth))) or attempt == tries - 1:
                return done, truth
            print("try %d, the fault did not matter: %s %s (%s) %s" % (
                attempt + 1, done["state"], done.get("error_code"), done.get("error_msg"), truth["stats"]),
                file=sys.stderr)

    def submit_until_driving(self):
        """A job that is driving to the object: a job that fails before it (localisation refused,
        say) is submitted again, up to three times."""
        for _ in range(3):
            job = self.submit()
            seen = self.wait_job(job["id"], until=("navigating_to_object",) + TERMINAL)
            if seen["state"] not in TERMINAL:
                return job
            print("before driving: %s (%s)" % (seen.get("error_code"), seen.get("error_msg")), file=sys.stderr)
        self.fail("no job reached navigating_to_object in three tries")

    def wait_job(self, job_id, timeout=600, until=TERMINAL):
        deadline = time.time() + timeout
        job = None
        while time.time() < deadline:
            job = self.server.request("GET", "/api/v1/jobs/" + job_id).json()
            if job["state"] in until or job.get("phase") in until:
                return job
            time.sleep(0.2)
        self.fail("job %s did not reach %s: %r" % (job_id, until, job))

    def object_of(self, truth, oid):
        for o in truth["objects"]:
            if o["id"] == oid:
                return o
        self.fail("object %d not in the ground truth" % oid)

    def assert_placed(self, truth, task):
        placed = [oid for oid in task["pick"]["matches"]
                  if self.object_of(truth, oid).get("support_id") == task["place_id"]
                  or self.inside(truth, oid, task["place_id"])]
        self.assertTrue(placed, "no object of %r ended in/on %r: %r" % (
            task["pick"]["text"], task["place"]["text"], [self.object_of(truth, o) for o in task["pick"]["matches"]]))

    def inside(self, truth, oid, place_id):
        p = self.object_of(truth, oid)["position"]
        box = self.object_of(truth, place_id)["bounds"]
        return all(box["min"][k] - 0.02 <= p[k] <= box["max"][k] + 0.02 for k in (0, 1)) and \
            box["min"][2] - 0.02 <= p[2] <= box["max"][2] + 0.3

    # ---- the tests
    def test_1_job_succeeds_and_the_object_is_in_the_receptacle(self):
        # The task succeeds cleanly (no hard collision on the way) in about two of three tries at
        # this click error (docs/task.md lists why the others fail): up to five tries, each with a
        # fresh simulator, until one succeeds without a hard collision; the failures are printed so
        # a regression in the rate shows in the log. The last try is checked whatever it did.
        tries = 5
        for attempt in range(tries):
            sim = self.sim()
            try:
                self.align(sim)
                job = self.submit()
                self.assertEqual(job["state"], "queued")
                done = self.wait_job(job["id"])
                # The head camera, as the web app's Robot page shows it.
                r = self.server.request("GET", "/api/v1/robot/camera.png")
                self.assertEqual(r.status, 200, r)
                self.assertEqual(r.headers.get("content-type"), "image/png")
                width, height = harness.decode_png(r.body)[:2]
                self.assertGreater(width * height, 0)
            finally:
                truth = sim.stop()
            hard = truth["stats"].get("hard_collisions", 0)
            if done["state"] == "succeeded" and hard == 0:
                break
            print("try %d: %s (%s), %d hard collisions" % (
                attempt + 1, done["state"] if done["state"] == "succeeded" else done.get("error_code"),
                done.get("error_msg"), hard), file=sys.stderr)
        self.assertEqual(done["state"], "succeeded", done)
        self.assert_placed(truth, self.task)
        self.assertEqual(truth["stats"].get("hard_collisions", 0), 0, truth["stats"])
        phases = [t["phase"] for t in done.get("timings", [])]
        for phase in ("localizing", "navigating_to_object", "grasping", "navigating_to_receptacle", "dropping"):
            self.assertIn(phase, phases, done)

    def test_2_failed_grasp_is_retried(self):
        done, truth = self.run_until_phase(["fail_next_grasp"], ("grasping",),
                                           fired=lambda truth: truth["stats"]["grasp_failures"] >= 1)
        self.assertIn(done["state"], ("succeeded", "failed"), done)
        reached = {t.get("phase") for t in done.get("timings", [])}
        if done["state"] == "failed" and "lifting" not in reached:
            # The grasp never held: the job says so.
            self.assertEqual(done["error_code"], "grasp_failed", done)
        else:
            # The failed grasp was retried and held; what came after (the drive to the receptacle,
            # the drop) is test_1's business.
            self.assertGreaterEqual(done["attempts"], 1, done)
            if done["state"] == "succeeded":
                self.assert_placed(truth, self.task)
        self.assertGreaterEqual(truth["stats"]["grasp_failures"], 1, truth["stats"])

    def test_3_moved_object_is_found_elsewhere_or_reported(self):
        oid = self.task["pick_id"]
        obj = next(o for o in self.scene["objects"] if o["id"] == oid)
        x, y = obj["pose_world"]["t"][0], obj["pose_world"]["t"][1]
        # Moved 0.25 m: the map no longer shows it where it was. The simulator sets a moved object on
        # the topmost surface there; in seed 1 that is the top of the can's own shelf, 1.39 m up, above
        # what the lift reaches, so a robot that finds it there must say `unreachable`.
        done, truth = self.run_until_phase(["move_object=%d:%.3f,%.3f" % (oid, x + 0.25, y)],
                                           ("perceiving_object", "grasping"))
        self.assertIn(done["state"], ("succeeded", "failed"), done)
        if done["state"] == "failed":
            self.assertIn(done["error_code"], ("object_not_found", "grasp_failed", "unreachable"), done)
            if done["error_code"] == "unreachable":
                self.assertIn(self.task["pick"]["text"], done["error_msg"], done)
        else:
            self.assert_placed(truth, self.task)

    def test_4_cancel_mid_navigation_stops_the_base(self):
        sim = self.sim()
        try:
            self.align(sim)
            job = self.submit_until_driving()
            r = self.server.request("POST", "/api/v1/jobs/%s/cancel" % job["id"])
            self.assertIn(r.status, (200, 202), r)
            t0 = time.time()
            done = self.wait_job(job["id"], timeout=30)
            self.assertEqual(done["state"], "canceled", done)
            self.assertLess(time.time() - t0, 5, "cancel took too long")
            time.sleep(0.5)
            robot = self.server.request("GET", "/api/v1/robot").json()
            self.assertLess(abs(robot.get("linear_velocity", 0)), 0.02, robot)
        finally:
            sim.stop()

    def test_5_link_drop_fails_the_job_quickly(self):
        sim = self.sim("drop_link=3:60")
        try:
            self.align(sim)
            job = self.submit()
            done = self.wait_job(job["id"], timeout=120)
        finally:
            sim.stop()
        self.assertEqual(done["state"], "failed", done)
        self.assertEqual(done["error_code"], "robot_link_lost", done)

    def test_6_kill9_mid_job_is_interrupted_after_restart(self):
        sim = self.sim()
        try:
            self.align(sim)
            job = self.submit_until_driving()
            self.server.kill9()
            type(self).server = self.start_server()
            done = self.wait_job(job["id"], timeout=30)
            self.assertEqual(done["state"], "failed", done)
            self.assertEqual(done["error_code"], "interrupted", done)
        finally:
            sim.stop()


if __name__ == "__main__":
    harness.main()
