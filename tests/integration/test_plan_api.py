"""POST /api/v1/maps/{id}/plan on a real map of a synthetic home (labels backend): both legs come
back with the query answer, target, base goal (pose, score terms, IK) and path; the overlay
occupancy.png?overlay=plan:<id> draws them (the picture differs from the plain one where the path
and goals are); a label the home lacks ends its leg with not_found; bad bodies name the field;
unknown maps and plans are 404; maps not ready and geometry-only maps are 409."""

import base64
import io
import json
import os
import shutil
import sys
import tempfile
import unittest
import zipfile

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402
from test_maps import scan_bytes  # noqa: E402 (one cached synthetic home per run)

FRAMES = 300  # 10 s of scan: enough views for several labels to be `found`
PICK_RGB = (30, 100, 230)
PLACE_RGB = (235, 130, 20)


def free_cell_near_centre(grid):
    """Map x, y of the free cell (inflated grid) nearest the grid's centre."""
    cells = base64.b64decode(grid["inflated"])
    w, h, res = grid["width"], grid["height"], grid["resolution"]
    ox, oy = grid["origin"]
    best = None
    for j in range(h):
        for i in range(w):
            if cells[j * w + i] != 0:
                continue
            d = (i - w / 2) ** 2 + (j - h / 2) ** 2
            if best is None or d < best[0]:
                best = (d, i, j)
    assert best, "no free cell"
    return ox + res * (best[1] + 0.5), oy + res * (best[2] + 0.5)


class PlanApi(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.data = harness.temp_dir("okrobot-plan-")
        cls.server = harness.ServerProcess(data_dir=cls.data).start()
        cls.scan = harness.upload_scan(cls.server, scan_bytes(FRAMES))
        r = cls.server.request("POST", "/api/v1/maps", body={"scan_id": cls.scan["id"]})
        assert r.status == 202, r
        cls.map = harness.wait_map(cls.server, r.json()["id"])
        assert cls.map["state"] == "ready", cls.map
        grid = cls.server.request("GET", "/api/v1/maps/%s/grid" % cls.map["id"]).json()
        x, y = free_cell_near_centre(grid)
        cls.start = {"x": x, "y": y, "yaw": 0.0}
        # Labels of the home that the short scan found (picks), and all its labels (places).
        with zipfile.ZipFile(io.BytesIO(scan_bytes(FRAMES))) as z:
            scene = json.loads(z.read("okrobot/scene.json"))
        labels = sorted({o["label"] for o in scene["objects"] if o.get("kind") != "structure"})
        found = []
        for label in labels:
            r = cls.server.request("POST", "/api/v1/maps/%s/query" % cls.map["id"], body={"text": label})
            if r.json()["status"] == "found":
                found.append(label)
        assert found, labels
        cls.found = found
        cls.labels = found + [label for label in labels if label not in found]

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()
        shutil.rmtree(cls.data, ignore_errors=True)

    def plan(self, body, map_id=None, server=None):
        return (server or self.server).request("POST", "/api/v1/maps/%s/plan" % (map_id or self.map["id"]), body=body)

    def good_plan(self):
        """The first (pick, place) pair of found labels whose pick leg plans fully."""
        last = None
        for pick in self.found:
            for place in self.labels:
                if pick == place:
                    continue
                r = self.plan({"pick": pick, "place": place, "start": self.start})
                self.assertEqual(r.status, 200, r)
                last = r.json()
                if last["pick"]["ok"]:
                    return last
        self.fail("no pick leg planned: %s" % json.dumps(last)[:2000])

    def test_preview_has_both_legs(self):
        out = self.good_plan()
        self.assertTrue(out["plan_id"].startswith("plan_"))
        self.assertEqual(out["map_id"], self.map["id"])
        self.assertEqual(out["frame"], "map")
        self.assertEqual(out["start"], self.start)
        pick = out["pick"]
        self.assertEqual(pick["reason"], "ok")
        self.assertEqual(pick["query"]["status"], "found")
        best = pick["query"]["candidates"][0]
        # The target is the best candidate's centre.
        for a, b in zip(pick["target"], best["center"]):
            self.assertAlmostEqual(a, b, places=4)
        goal = pick["base_goal"]
        self.assertTrue(goal["ok"])
        self.assertEqual(goal["ik"]["status"], "ok")
        for key in ("distance_m", "standoff", "clearance", "total"):
            self.assertIn(key, goal["score"])
        self.assertLess(goal["score"]["distance_m"], 1.0)
        # The straight lines from the goal to the target, counted through the map's voxels.
        reach = goal["reach"]
        self.assertGreaterEqual(reach["arm_blocked"], 0)
        self.assertGreaterEqual(reach["camera_blocked"], 0)
        self.assertEqual(reach["behind_obstacle"], reach["arm_blocked"] > 0 or reach["camera_blocked"] > 0)
        path = pick["path"]
        self.assertTrue(path["ok"])
        self.assertGreaterEqual(len(path["waypoints"]), 1)
        last = path["waypoints"][-1]
        self.assertAlmostEqual(last["x"], goal["pose"]["x"], places=6)
        self.assertAlmostEqual(last["y"], goal["pose"]["y"], places=6)
        self.assertAlmostEqual(last["yaw"], goal["pose"]["yaw"], places=6)
        first = path["waypoints"][0]
        self.assertLess(((first["x"] - self.start["x"]) ** 2 + (first["y"] - self.start["y"]) ** 2) ** 0.5, 0.5)
        self.assertGreaterEqual(path["length_m"], 0)
        # The place leg: its query answer, and when found its target over the candidate's top.
        place = out["place"]
        self.assertIn(place["query"]["status"], ("found", "ambiguous", "not_found"))
        if place["target"] is not None:
            top = place["query"]["candidates"][0]["max"][2]
            self.assertAlmostEqual(place["target"][2], top + 0.2, places=4)
        if place["path"] is not None and place["path"]["ok"]:
            p0 = place["path"]["waypoints"][0]
            self.assertLess(((p0["x"] - goal["pose"]["x"]) ** 2 + (p0["y"] - goal["pose"]["y"]) ** 2) ** 0.5, 0.5)
        self.assertEqual(out["overlay"], "/api/v1/maps/%s/occupancy.png?overlay=plan:%s" % (self.map["id"], out["plan_id"]))

    def test_overlay_draws_the_plan(self):
        out = self.good_plan()
        plain = self.server.request("GET", "/api/v1/maps/%s/occupancy.png" % self.map["id"])
        drawn = self.server.request("GET", out["overlay"])
        self.assertEqual(plain.status, 200, plain)
        self.assertEqual(drawn.status, 200, drawn)
        self.assertEqual(drawn.headers.get("content-type"), "image/png")
        self.assertNotEqual(plain.body, drawn.body)
        w1, h1, c1, rows1 = harness.decode_png(plain.body)
        w2, h2, c2, rows2 = harness.decode_png(drawn.body)
        self.assertEqual((w1, h1, c1), (w2, h2, c2))
        changed = sum(1 for a, b in zip(b"".join(rows1), b"".join(rows2)) if a != b)
        self.assertGreater(changed, 30)
        # The pick leg's colour is on the picture (its base goal ring and heading arrow at least).
        pixels = b"".join(rows2)
        colours = {tuple(pixels[k:k + 3]) for k in range(0, len(pixels), 3)}
        self.assertIn(PICK_RGB, colours)
        # Layers combine; an unknown or malformed plan overlay is refused naming the field.
        both = self.server.request("GET", out["overlay"] + ",inflated")
        self.assertEqual(both.status, 200, both)
        r = self.server.request("GET", "/api/v1/maps/%s/occupancy.png?overlay=plan:plan_nope" % self.map["id"])
        self.assertEqual(r.status, 404, r)
        self.assertEqual(r.json()["field"], "overlay")
        r = self.server.request("GET", "/api/v1/maps/%s/occupancy.png?overlay=plan:" % self.map["id"])
        self.assertEqual(r.status, 400, r)
        self.assertEqual(r.json()["field"], "overlay")

    def test_a_label_the_home_lacks_ends_the_leg(self):
        r = self.plan({"pick": "giraffe", "place": self.labels[0], "start": self.start})
        self.assertEqual(r.status, 200, r)
        out = r.json()
        self.assertFalse(out["ok"])
        self.assertEqual(out["pick"]["reason"], "not_found")
        self.assertEqual(out["pick"]["query"]["status"], "not_found")
        self.assertIsNone(out["pick"]["target"])
        self.assertIsNone(out["pick"]["base_goal"])
        self.assertIsNone(out["pick"]["path"])
        # The overlay of a partial plan still renders.
        self.assertEqual(self.server.request("GET", out["overlay"]).status, 200)

    def test_start_off_the_map_is_a_reason_not_an_error(self):
        r = self.plan({"pick": self.found[0], "place": self.labels[-1], "start": {"x": 500.0, "y": 500.0}})
        self.assertEqual(r.status, 200, r)
        self.assertEqual(r.json()["pick"]["reason"], "start_outside_grid")

    def test_bad_bodies_name_the_field(self):
        ok = {"pick": "mug", "place": "sink", "start": {"x": 0, "y": 0}}
        cases = [({"place": "sink", "start": ok["start"]}, "pick"),
                 ({"pick": "", "place": "sink", "start": ok["start"]}, "pick"),
                 ({"pick": "the", "place": "sink", "start": ok["start"]}, "pick"),
                 ({"pick": "mug", "start": ok["start"]}, "place"),
                 ({"pick": "mug", "place": 3, "start": ok["start"]}, "place"),
                 ({"pick": "mug", "place": "sink"}, "start"),
                 ({"pick": "mug", "place": "sink", "start": [0, 0]}, "start"),
                 ({"pick": "mug", "place": "sink", "start": {"y": 0}}, "start.x"),
                 ({"pick": "mug", "place": "sink", "start": {"x": "1", "y": 0}}, "start.x"),
                 ({"pick": "mug", "place": "sink", "start": {"x": 0, "y": 0, "yaw": "n"}}, "start.yaw"),
                 ({"pick": "mug", "place": "sink", "start": {"x": 0, "y": 0, "z": 1}}, "start.z"),
                 (dict(ok, bogus=1), "bogus")]
        for body, field in cases:
            r = self.plan(body)
            self.assertEqual(r.status, 400, (body, r))
            problem = r.json()
            self.assertEqual(problem["field"], field, (body, problem))
            self.assertTrue(r.headers.get("content-type", "").startswith("application/problem+json"), r.headers)
        r = self.plan(ok, map_id="map_nope")
        self.assertEqual(r.status, 404, r)
        self.assertEqual(r.json()["field"], "id")

    def test_map_not_ready_is_a_conflict(self):
        r = self.server.request("POST", "/api/v1/maps", body={"scan_id": self.scan["id"]})
        self.assertEqual(r.status, 202, r)
        map_id = r.json()["id"]
        self.server.request("POST", "/api/v1/maps/%s/cancel" % map_id)
        state = self.server.request("GET", "/api/v1/maps/%s" % map_id).json()["state"]
        if state == "ready":
            self.skipTest("the build finished before the cancel")
        r = self.plan({"pick": "mug", "place": "sink", "start": self.start}, map_id=map_id)
        self.assertEqual(r.status, 409, r)

    def test_geometry_only_map_is_a_conflict(self):
        # A server with the geometry-only backend: its own map has no embeddings, and the labels
        # map cannot be read by it either.
        self.server.stop()
        other = harness.ServerProcess(data_dir=self.data, overrides=["perception.backend=none"]).start()
        try:
            r = other.request("POST", "/api/v1/maps", body={"scan_id": self.scan["id"]})
            self.assertEqual(r.status, 202, r)
            geometry = harness.wait_map(other, r.json()["id"])
            self.assertEqual(geometry["state"], "ready", geometry)
            r = self.plan({"pick": "mug", "place": "sink", "start": self.start}, map_id=geometry["id"], server=other)
            self.assertEqual(r.status, 409, r)
            r = self.plan({"pick": "mug", "place": "sink", "start": self.start}, server=other)
            self.assertEqual(r.status, 409, r)
            self.assertEqual(r.json()["code"], "encoder_mismatch")
        finally:
            other.stop()
            self.server.start()


class ArmPlannerConfig(unittest.TestCase):
    def test_unknown_arm_planner_fails_start_up_listing_the_valid_ones(self):
        import subprocess
        harness.require_binary(self)
        with tempfile.TemporaryDirectory() as data:
            p = subprocess.run([harness.BINARY, "serve", "--data", data, "--listen", "127.0.0.1:0",
                                "--set", "planning.arm=rrtstar"], capture_output=True, text=True, timeout=20)
        self.assertNotEqual(p.returncode, 0)
        self.assertIn("planning.arm", p.stderr)
        self.assertIn("rrtconnect", p.stderr)
        self.assertIn("prm", p.stderr)


if __name__ == "__main__":
    harness.main()
