"""Map quality on synthetic homes, through the real binary: `okrobot bench map --json` builds the
map of seeds 1-5 (60 s scans, labels backend with its realism on) and scores it against the true
occupancy in the scene's world frame. The issue's targets are asserted here; the speed numbers the
same run prints are reported, not asserted (speed is for benchmarks)."""

import json
import os
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

KEYS = ["obstacle_precision", "obstacle_recall", "free_false_rate", "obstacle_iou", "floor_error_m",
        "tilt_error_deg", "object_center_error_m", "build_s", "decode_only_s", "threads", "frames"]
class MapQuality(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        # The defaults: pose refinement on (the object target needs it, see README Maps).
        cls.result = harness.bench("map", "--seeds", "1-5", "--threads", "2")
        print(json.dumps({k: cls.result[k] for k in KEYS}), file=sys.stderr)

    def test_same_keys_every_time(self):
        for key in KEYS:
            self.assertIn(key, self.result)
        self.assertEqual(self.result["frames"], 1800)
        self.assertEqual(len(self.result["per_seed"]), 5)

    def test_obstacles(self):
        self.assertGreaterEqual(self.result["obstacle_precision"], 0.97)
        self.assertGreaterEqual(self.result["obstacle_recall"], 0.95)
        self.assertLessEqual(self.result["free_false_rate"], 0.01)
        # Reported, with no target of its own; but a map that lost its obstacles would show here.
        self.assertGreater(self.result["obstacle_iou"], 0.3)

    def test_floor(self):
        self.assertLess(self.result["floor_error_m"], 0.02)
        self.assertLess(self.result["tilt_error_deg"], 1.0)

    def test_objects(self):
        self.assertIsNotNone(self.result["object_center_error_m"])
        for row in self.result["per_seed"]:
            self.assertGreater(row["objects_scored"], 0, row)
        # The target: every object within 0.10 m (measured max 0.090 m with pose refinement,
        # the default; 0.102 m without it, a remote of seed 3 seen only where the scan's poses had
        # drifted 7 cm).
        self.assertLess(self.result["object_center_error_m"], 0.10)

    def test_pose_refinement_brings_cameras_closer_to_the_true_walk(self):
        for row in self.result["per_seed"]:
            self.assertTrue(row["pose_refinement"]["enabled"], row)
            self.assertGreater(row["pose_refinement"]["accepted"], 0, row)
        # Over the five walks: the largest camera error and the mean of each walk's mean error.
        self.assertLess(self.result["pose_error_m"], self.result["reported_pose_error_m"])
        refined = sum(r["pose_error_m"]["mean"] for r in self.result["per_seed"])
        reported = sum(r["reported_pose_error_m"]["mean"] for r in self.result["per_seed"])
        self.assertLess(refined, 0.95 * reported)

    def test_bad_arguments_are_refused(self):
        out = subprocess.run([harness.BINARY, "bench", "map", "--seeds", "5-1"], capture_output=True, text=True)
        self.assertEqual(out.returncode, 2)
        self.assertIn("--seeds", out.stderr)
        out = subprocess.run([harness.BINARY, "bench", "tasks", "--click-error", "x"], capture_output=True, text=True)
        self.assertEqual(out.returncode, 2)
        self.assertIn("--click-error", out.stderr)


if __name__ == "__main__":
    harness.main()
