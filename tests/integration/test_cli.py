"""The okrobot binary's subcommands as a user runs them: help texts, exit codes, `synth` ->
`scan inspect --json`, `lzfse -e/-d` round trip and refusal of the malformed test vector."""

import json
import os
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402


def run(*args, timeout=300):
    return subprocess.run([harness.BINARY] + list(args), capture_output=True, text=True, timeout=timeout)


@unittest.skipUnless(os.path.exists(harness.BINARY), "okrobot binary not built")
class CliTest(unittest.TestCase):
    def test_help_lists_every_command_and_each_has_help(self):
        p = run("--help")
        self.assertEqual(p.returncode, 0)
        for name in ("serve", "sim", "synth", "scan", "lzfse", "map", "bench"):
            self.assertIn(name, p.stdout)
        for name in ("serve", "sim", "synth", "scan", "lzfse", "map"):
            p = run(name, "--help")
            self.assertEqual(p.returncode, 0, (name, p.stderr))
            self.assertIn("--", p.stdout + p.stderr, name)
        p = run("serve", "--help")
        for flag in ("--config", "--listen", "--data", "--set"):
            self.assertIn(flag, p.stdout)

    def test_unknown_command_and_bad_arguments(self):
        p = run("frobnicate")
        self.assertEqual(p.returncode, 2)
        self.assertIn("unknown command", p.stderr)
        p = run("map", "build")
        self.assertEqual(p.returncode, 2)  # usage: SCAN and --out are missing
        self.assertIn("missing SCAN", p.stderr)
        p = run("bench", "tasks", "--max-tasks", "0")
        self.assertEqual(p.returncode, 2)
        self.assertIn("--max-tasks", p.stderr)

    def test_synth_then_inspect_json(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "h.r3d")
            p = run("synth", "--seed", "2", "--frames", "40", "--out", path, "--quiet")
            self.assertEqual(p.returncode, 0, p.stderr)
            p = run("scan", "inspect", path, "--json")
            self.assertEqual(p.returncode, 0, p.stderr)
            info = json.loads(p.stdout)
            self.assertEqual(info["frames"], 40)
            self.assertEqual(info["camera_type"], "lidar")
            self.assertEqual(info["rgb_size"], [720, 960])
            self.assertEqual(len(info["depth_size"]), 2)
            self.assertTrue(info["has_confidence"])
            self.assertLess(0.1, info["depth_m"]["min"])
            self.assertLessEqual(info["depth_m"]["min"], info["depth_m"]["median"])
            self.assertLessEqual(info["depth_m"]["median"], info["depth_m"]["max"])
            self.assertGreater(info["trajectory_m"], 0)
            self.assertAlmostEqual(info["duration_s"], 40 / info["fps"], delta=0.1)
            p = run("scan", "inspect", os.path.join(tmp, "missing.r3d"))
            self.assertNotEqual(p.returncode, 0)

    def test_lzfse_round_trip_and_rejection(self):
        with tempfile.TemporaryDirectory() as tmp:
            raw = os.path.join(tmp, "raw")
            data = (b"okrobot lzfse " * 5000) + os.urandom(3000)
            open(raw, "wb").write(data)
            for mode in ([], ["--lzvn"], ["--stored"]):
                enc, dec = os.path.join(tmp, "enc"), os.path.join(tmp, "dec")
                p = run("lzfse", "-e", raw, enc, *mode)
                self.assertEqual(p.returncode, 0, (mode, p.stderr))
                p = run("lzfse", "-d", enc, dec)
                self.assertEqual(p.returncode, 0, (mode, p.stderr))
                self.assertEqual(open(dec, "rb").read(), data, mode)
            bad = os.path.join(harness.SHARED_DIR, "testdata/lzfse/special/null.vx2.lzfse")
            if os.path.exists(bad):
                p = run("lzfse", "-d", bad, os.path.join(tmp, "out"))
                self.assertEqual(p.returncode, 1)
                self.assertIn("offset", p.stderr)


if __name__ == "__main__":
    harness.main()
