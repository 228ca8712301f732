"""Scan uploads through the real server: tus 1.0 (creation, HEAD, PATCH with offsets, resume
after a dropped connection and after kill -9, termination, limits), plain POST /api/v1/scans,
indexing into ready/invalid scans, and the scan read routes. Scans are written by `okrobot synth`
(a real .r3d) or are broken files made here."""

import base64
import hashlib
import http.client
import io
import json
import os
import shutil
import socket
import sys
import time
import unittest
import zipfile

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

TUS = {"Tus-Resumable": "1.0.0"}


synth_scan = harness.synth_scan
wait_scan = harness.wait_scan


def create_upload(server, length, filename="home.r3d"):
    meta = "filename " + base64.b64encode(filename.encode()).decode()
    r = server.request("POST", "/api/v1/uploads", headers=dict(TUS, **{"Upload-Length": str(length),
                                                                        "Upload-Metadata": meta}))
    assert r.status == 201, r
    return r.headers["location"]


def patch(server, location, offset, data):
    return server.request("PATCH", location, body=data, headers=dict(TUS, **{
        "Upload-Offset": str(offset), "Content-Type": "application/offset+octet-stream"}))


class UploadTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.tmp = harness.temp_dir("okrobot-upl-")
        cls.scan_path = synth_scan(os.path.join(cls.tmp, "home.r3d"))
        with open(cls.scan_path, "rb") as f:
            cls.scan_bytes = f.read()
        cls.server = harness.ServerProcess(overrides=["uploads.max_bytes=%d" % (64 << 20)]).start()

    @classmethod
    def tearDownClass(cls):
        cls.server.cleanup()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_options_advertises_tus(self):
        r = self.server.request("OPTIONS", "/api/v1/uploads")
        self.assertEqual(r.status, 204)
        self.assertEqual(r.headers["tus-version"], "1.0.0")
        self.assertIn("creation", r.headers["tus-extension"])
        self.assertIn("termination", r.headers["tus-extension"])
        self.assertEqual(int(r.headers["tus-max-size"]), 64 << 20)

    def test_tus_upload_in_chunks_registers_a_ready_scan(self):
        data = self.scan_bytes
        location = create_upload(self.server, len(data))
        head = self.server.request("HEAD", location, headers=TUS)
        self.assertEqual((head.status, head.headers["upload-offset"]), (200, "0"))
        offset = 0
        step = len(data) // 3 + 1
        while offset < len(data):
            r = patch(self.server, location, offset, data[offset:offset + step])
            self.assertEqual(r.status, 204, r)
            offset = int(r.headers["upload-offset"])
        scan_id = r.headers["x-scan-id"]
        self.assertEqual(self.server.request("GET", location).json()["scan_id"], scan_id)
        row = wait_scan(self.server, scan_id)
        self.assertEqual(row["state"], "ready", row)
        self.assertEqual(row["name"], "home.r3d")
        self.assertEqual(row["frames"], 30)
        self.assertEqual(row["camera_type"], "lidar")
        self.assertEqual(row["size_bytes"], len(data))
        with open(os.path.join(self.server.data_dir, "scans", scan_id + ".r3d"), "rb") as f:
            self.assertEqual(hashlib.sha256(f.read()).hexdigest(), hashlib.sha256(data).hexdigest())
        thumb = self.server.request("GET", "/api/v1/scans/%s/thumbnail.jpg" % scan_id)
        self.assertEqual((thumb.status, thumb.body[:2]), (200, b"\xff\xd8"))
        frame = self.server.request("GET", "/api/v1/scans/%s/frames/5.jpg" % scan_id)
        self.assertEqual((frame.status, frame.headers["content-type"]), (200, "image/jpeg"))
        depth = self.server.request("GET", "/api/v1/scans/%s/frames/5/depth.png" % scan_id)
        self.assertEqual((depth.status, depth.body[:4]), (200, b"\x89PNG"))
        missing = self.server.request("GET", "/api/v1/scans/%s/frames/999.jpg" % scan_id)
        self.assertEqual(missing.status, 404)
        self.assertIn("999", missing.json()["detail"])
        ids = [s["id"] for s in self.server.request("GET", "/api/v1/scans").json()["scans"]]
        self.assertIn(scan_id, ids)

    def test_offset_mismatch_is_409_and_bad_headers_are_refused(self):
        location = create_upload(self.server, 100)
        r = patch(self.server, location, 10, b"x" * 10)
        self.assertEqual(r.status, 409, r)
        self.assertEqual(r.json()["field"], "Upload-Offset")
        self.assertEqual(r.headers["tus-resumable"], "1.0.0", "tus errors carry Tus-Resumable too")
        r = self.server.request("PATCH", location, body=b"x", headers={"Upload-Offset": "0",
                                "Content-Type": "application/offset+octet-stream"})
        self.assertEqual(r.status, 412, r)
        r = self.server.request("PATCH", location, body=b"x", headers=dict(TUS, **{"Upload-Offset": "0",
                                "Content-Type": "text/plain"}))
        self.assertEqual(r.status, 415, r)
        r = patch(self.server, location, 0, b"x" * 101)
        self.assertEqual(r.status, 413, r)
        r = self.server.request("POST", "/api/v1/uploads", headers=dict(TUS, **{"Upload-Length": "abc"}))
        self.assertEqual((r.status, r.json()["field"]), (400, "Upload-Length"))

    def test_too_large_upload_refused_before_any_byte(self):
        r = self.server.request("POST", "/api/v1/uploads", headers=dict(TUS, **{"Upload-Length": str(65 << 20)}))
        self.assertEqual(r.status, 413, r)
        self.assertEqual(r.json()["field"], "Upload-Length")
        before = set(os.listdir(os.path.join(self.server.data_dir, "uploads")))
        conn = http.client.HTTPConnection("127.0.0.1", self.server.port, timeout=10)
        conn.putrequest("POST", "/api/v1/scans")
        conn.putheader("Content-Length", str(65 << 20))
        conn.endheaders()
        resp = conn.getresponse()
        self.assertEqual(resp.status, 413)
        conn.close()
        self.assertEqual(set(os.listdir(os.path.join(self.server.data_dir, "uploads"))), before)

    def test_termination(self):
        location = create_upload(self.server, 1000)
        self.assertEqual(patch(self.server, location, 0, b"a" * 100).status, 204)
        part = os.path.join(self.server.data_dir, "uploads", location.rsplit("/", 1)[1] + ".part")
        self.assertTrue(os.path.exists(part))
        self.assertEqual(self.server.request("DELETE", location, headers=TUS).status, 204)
        self.assertFalse(os.path.exists(part))
        self.assertEqual(self.server.request("HEAD", location, headers=TUS).status, 404)

    def test_resume_after_dropped_connection(self):
        data = self.scan_bytes
        location = create_upload(self.server, len(data))
        # Send half the bytes of a PATCH that claims the whole file, then drop the connection.
        sock = socket.create_connection(("127.0.0.1", self.server.port))
        half = len(data) // 2
        sock.sendall(("PATCH %s HTTP/1.1\r\nHost: x\r\nTus-Resumable: 1.0.0\r\nUpload-Offset: 0\r\n"
                      "Content-Type: application/offset+octet-stream\r\nContent-Length: %d\r\n\r\n"
                      % (location, len(data))).encode() + data[:half])
        time.sleep(0.5)
        sock.close()
        time.sleep(0.3)
        # As tus clients do: HEAD, PATCH from there, and on 409 (the server had not yet noticed the
        # old connection died; this PATCH stopped it) HEAD and PATCH once more.
        for attempt in range(3):
            offset = int(self.server.request("HEAD", location, headers=TUS).headers["upload-offset"])
            self.assertGreater(offset, 0)
            self.assertLessEqual(offset, half)
            r = patch(self.server, location, offset, data[offset:])
            if r.status != 409:
                break
            time.sleep(0.2)
        self.assertEqual(r.status, 204, r)
        row = wait_scan(self.server, r.headers["x-scan-id"])
        self.assertEqual(row["state"], "ready")

    def test_plain_post(self):
        r = self.server.request("POST", "/api/v1/scans?name=kitchen.r3d", body=self.scan_bytes,
                                headers={"Content-Type": "application/octet-stream"})
        self.assertEqual(r.status, 201, r)
        self.assertEqual(r.json()["state"], "indexing")
        row = wait_scan(self.server, r.json()["id"])
        self.assertEqual((row["state"], row["name"]), ("ready", "kitchen.r3d"))
        self.assertEqual(self.server.request("DELETE", "/api/v1/scans/" + row["id"]).status, 204)
        self.assertEqual(self.server.request("GET", "/api/v1/scans/" + row["id"]).status, 404)

    def test_broken_files_become_invalid_scans_with_reasons(self):
        zip_bytes = harness.zip_bytes
        good = zipfile.ZipFile(io.BytesIO(self.scan_bytes))
        meta = json.loads(good.read("metadata"))
        bad_poses = dict(meta, poses=meta["poses"][:-1])
        nan_k = json.dumps(dict(meta, K=[float("nan")] * 9)).replace("NaN", "1e999")
        cases = {
            "not a zip": b"hello, this is not a zip file" * 10,
            "no metadata": zip_bytes({"rgbd/0.jpg": b"x"}),
            "bad json": zip_bytes({"metadata": b"{not json"}),
            "pose count": zip_bytes({"metadata": json.dumps(bad_poses), **{n: good.read(n) for n in good.namelist()
                                                                          if n.startswith("rgbd/")}}),
            "nan K": zip_bytes({"metadata": nan_k}),
            "traversal": zip_bytes({"metadata": json.dumps(meta), "../evil": b"x"}),
            "metadata only": zip_bytes({"metadata": json.dumps(meta)}),
        }
        for what, data in cases.items():
            r = self.server.request("POST", "/api/v1/scans?name=broken.r3d", body=data)
            self.assertEqual(r.status, 201, (what, r))
            row = wait_scan(self.server, r.json()["id"])
            self.assertEqual(row["state"], "invalid", (what, row))
            self.assertTrue(row["error"], what)
            frame = self.server.request("GET", "/api/v1/scans/%s/frames/0.jpg" % row["id"])
            self.assertEqual(frame.status, 409, what)
        self.assertEqual(self.server.request("GET", "/healthz").status, 200)


class UploadRestartTest(unittest.TestCase):
    def test_resume_after_kill9(self):
        harness.require_binary(self)
        tmp = harness.temp_dir("okrobot-upl-")
        data = open(synth_scan(os.path.join(tmp, "home.r3d"), frames=20, seed=4), "rb").read()
        server = harness.ServerProcess()
        try:
            server.start()
            location = create_upload(server, len(data))
            third = len(data) // 3
            self.assertEqual(patch(server, location, 0, data[:third]).status, 204)
            server.kill9()
            server.start()
            offset = int(server.request("HEAD", location, headers=TUS).headers["upload-offset"])
            self.assertEqual(offset, third)
            r = patch(server, location, offset, data[offset:])
            self.assertEqual(r.status, 204, r)
            row = wait_scan(server, r.headers["x-scan-id"])
            self.assertEqual(row["state"], "ready", row)
            with open(os.path.join(server.data_dir, "scans", row["id"] + ".r3d"), "rb") as f:
                self.assertEqual(hashlib.sha256(f.read()).digest(), hashlib.sha256(data).digest())
        finally:
            server.cleanup()
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    harness.main()
