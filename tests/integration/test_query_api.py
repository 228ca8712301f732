"""POST /api/v1/maps/{id}/query on a real map of a synthetic home (labels backend): a label the
home has comes back found or ambiguous with candidates whose thumbnails are JPEGs cropped from the
scan; a label it lacks is not_found; bad bodies name the field; a map built by another backend is
refused with encoder_mismatch; a geometry-only server cannot query."""

import io
import json
import os
import shutil
import sys
import unittest
import zipfile

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402
from test_maps import scan_bytes  # noqa: E402 (one cached synthetic home per run)


class QueryApi(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.data = harness.temp_dir("okrobot-query-")
        cls.server = harness.ServerProcess(data_dir=cls.data).start()
        cls.scan = harness.upload_scan(cls.server, scan_bytes(90))
        r = cls.server.request("POST", "/api/v1/maps", body={"scan_id": cls.scan["id"]})
        assert r.status == 202, r
        cls.map = harness.wait_map(cls.server, r.json()["id"])
        assert cls.map["state"] == "ready", cls.map

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()
        shutil.rmtree(cls.data, ignore_errors=True)

    def query(self, body, map_id=None):
        return self.server.request("POST", "/api/v1/maps/%s/query" % (map_id or self.map["id"]), body=body)

    def test_a_label_the_home_has_is_found_with_thumbnails(self):
        # The home's own labels (its ground truth, okrobot/scene.json): at least one of the things
        # the short scan saw must be found.
        with zipfile.ZipFile(io.BytesIO(scan_bytes(90))) as z:
            scene = json.loads(z.read("okrobot/scene.json"))
        labels = sorted({o["label"] for o in scene["objects"] if o.get("kind") != "structure"})
        self.assertTrue(labels)
        answers = {}
        for label in labels:
            r = self.query({"text": "the " + label, "k": 3})
            self.assertEqual(r.status, 200, r)
            answers[label] = r.json()
        found = [a for a in answers.values() if a["status"] in ("found", "ambiguous")]
        self.assertTrue(found, {k: (a["status"], a["best_similarity"]) for k, a in answers.items()})
        out = found[0]
        self.assertGreaterEqual(len(out["candidates"]), 1)
        self.assertLessEqual(len(out["candidates"]), 3)
        self.assertIn(out["parsed"]["object"], labels)
        best = out["candidates"][0]
        self.assertGreaterEqual(best["similarity"], out["threshold"])
        for lo, hi in zip(best["min"], best["max"]):
            self.assertLess(lo, hi)
        thumb = self.server.request("GET", best["thumbnail"])
        self.assertEqual(thumb.status, 200, thumb)
        self.assertEqual(thumb.headers.get("content-type"), "image/jpeg")
        self.assertEqual(thumb.body[:2], b"\xff\xd8")
        # An unknown query id or candidate number is a 404, a missing one a 400.
        base = "/api/v1/maps/%s/candidates/0.jpg" % self.map["id"]
        self.assertEqual(self.server.request("GET", base + "?query=q_nope").status, 404)
        self.assertEqual(self.server.request("GET", base).status, 400)

    def test_a_label_the_home_lacks_is_not_found(self):
        r = self.query({"text": "giraffe"})
        self.assertEqual(r.status, 200, r)
        out = r.json()
        self.assertEqual(out["status"], "not_found", out)
        self.assertEqual(out["candidates"], [])
        self.assertIn("giraffe", out["reason"])
        self.assertLess(out["best_similarity"], out["threshold"])

    def test_bad_bodies_name_the_field(self):
        for body, field in [({}, "text"), ({"text": ""}, "text"), ({"text": "mug", "k": 0}, "k"),
                            ({"text": "mug", "k": "3"}, "k"), ({"text": "mug", "bogus": 1}, "bogus"),
                            ({"text": "mug", "min_similarity": 2}, "min_similarity"), ({"text": "the"}, "text")]:
            r = self.query(body)
            self.assertEqual(r.status, 400, (body, r))
            self.assertEqual(r.json()["field"], field, (body, r.json()))
        self.assertEqual(self.query({"text": "mug"}, map_id="map_nope").status, 404)

    def test_another_encoder_is_refused_naming_both(self):
        # The same data dir served with the geometry-only backend: the labels map cannot be queried.
        self.server.stop()
        other = harness.ServerProcess(data_dir=self.data, overrides=["perception.backend=none"]).start()
        try:
            r = other.request("POST", "/api/v1/maps/%s/query" % self.map["id"], body={"text": "table"})
            self.assertEqual(r.status, 409, r)
            problem = r.json()
            self.assertEqual(problem["code"], "encoder_mismatch")
            self.assertIn("labels", problem["detail"])
            self.assertIn("none", problem["detail"])
        finally:
            other.stop()
            self.server.start()


if __name__ == "__main__":
    harness.main()
