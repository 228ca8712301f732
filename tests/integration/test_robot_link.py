"""The robot link end to end on loopback DDS: `okrobot sim` as the robot and, where it is wired,
`okrobot serve` with robot.link=dds as the client (GET /api/v1/robot, POST /api/v1/robot/stop).
The DdsLink half of the issue's "Done when" (drive, action, camera, link loss, reconnect) is
exercised without HTTP by the gtest SimLink.* in okrobot_unit_robot (run by ctest on its own)."""

import os
import signal
import subprocess
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

LOOPBACK_DDS = (
    '<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces>'
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    '<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers>'
    "</Discovery></Domain></CycloneDDS>"
)


def dds_env():
    env = dict(os.environ)
    env["CYCLONEDDS_URI"] = LOOPBACK_DDS
    return env


def unique_domain(salt):
    return 100 + (os.getpid() * 7 + salt) % 130


class Sim:
    """One `okrobot sim` process on `domain`."""

    def __init__(self, domain, *extra):
        self.proc = subprocess.Popen(
            [harness.BINARY, "sim", "--seed", "1", "--domain", str(domain), *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dds_env())
        line = self.proc.stdout.readline().decode()
        if not line.startswith("okrobot sim: ready"):
            self.proc.kill()
            raise RuntimeError("sim did not start: %r %s" % (line, self.proc.stderr.read().decode()))
        self.ready_line = line

    def kill(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait()
        self.proc.stdout.close()
        self.proc.stderr.close()


@unittest.skipUnless(os.path.exists(harness.BINARY), "okrobot binary not built")
class SimCli(unittest.TestCase):
    def test_help_and_bad_usage(self):
        r = subprocess.run([harness.BINARY, "sim", "--help"], capture_output=True)
        self.assertEqual(r.returncode, 0)
        self.assertIn(b"--faults", r.stdout)
        for bad in (["--seed", "1", "--domain", "999"], ["--seed", "x"], [], ["--seed", "1", "--faults", "meteor"],
                    ["--seed", "1", "--start", "1,2"]):
            r = subprocess.run([harness.BINARY, "sim", *bad], capture_output=True, env=dds_env())
            self.assertEqual(r.returncode, 2, (bad, r.stderr))

    def test_runs_and_publishes(self):
        r = subprocess.run([harness.BINARY, "sim", "--seed", "1", "--domain", str(unique_domain(11)),
                            "--duration", "3"], capture_output=True, env=dds_env(), timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue(r.stdout.startswith(b"okrobot sim: ready domain="), r.stdout)
        # about 30 Hz joint_states over 3 s
        stats = r.stderr.decode()
        count = int(stats.split("joint_states ")[1].split(",")[0])
        self.assertGreaterEqual(count, 80, stats)

    def test_scene_from_a_synth_scan(self):
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            scan = os.path.join(tmp, "home.r3d")
            r = subprocess.run([harness.BINARY, "synth", "--seed", "2", "--rooms", "2", "--frames", "5",
                                "--out", scan], capture_output=True, timeout=120)
            if r.returncode == 3:
                self.skipTest("okrobot synth not implemented in this build")
            self.assertEqual(r.returncode, 0, r.stderr)
            r = subprocess.run([harness.BINARY, "sim", "--scene", scan, "--domain", str(unique_domain(14)),
                                "--duration", "1"], capture_output=True, env=dds_env(), timeout=60)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn(b"ready", r.stdout)

    def test_start_pose_in_a_wall_is_refused(self):
        r = subprocess.run([harness.BINARY, "sim", "--seed", "1", "--domain", str(unique_domain(12)),
                            "--start", "-100,-100,0", "--duration", "1"], capture_output=True, env=dds_env())
        self.assertEqual(r.returncode, 2, r.stderr)


@unittest.skipUnless(os.path.exists(harness.BINARY), "okrobot binary not built")
class LinkThroughServer(unittest.TestCase):
    """GET /api/v1/robot and POST /api/v1/robot/stop with robot.link=dds against the sim."""

    def test_server_sees_sim_connect_drop_and_return(self):
        domain = unique_domain(13)
        server = harness.ServerProcess(overrides=["robot.link=dds", "robot.dds_domain=%d" % domain],
                                       env={"CYCLONEDDS_URI": LOOPBACK_DDS})
        server.start()
        sim = None
        try:
            r = server.request("GET", "/api/v1/robot")
            self.assertEqual(r.status, 200, r)
            self.assertFalse(r.json()["connected"], "no sim yet")
            sim = Sim(domain)

            def connected():
                reply = server.request("GET", "/api/v1/robot")
                return reply.status == 200 and reply.json().get("connected") is True

            deadline = time.time() + 20
            while time.time() < deadline and not connected():
                time.sleep(0.1)
            self.assertTrue(connected(), "server never saw the sim")
            r = server.request("POST", "/api/v1/robot/stop")
            self.assertLess(r.status, 300, r)
            sim.kill()
            killed = time.time()
            while time.time() - killed < 3 and connected():
                time.sleep(0.05)
            self.assertLess(time.time() - killed, 1.5 + 0.2, "connected=false too late")
            sim = Sim(domain)
            deadline = time.time() + 20
            while time.time() < deadline and not connected():
                time.sleep(0.1)
            self.assertTrue(connected(), "no reconnection after restart")
        finally:
            if sim:
                sim.kill()
            server.cleanup()


if __name__ == "__main__":
    unittest.main(verbosity=2)
