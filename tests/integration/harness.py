"""Shared helpers for integration tests: start the real okrobot binary on port 0 with a temp data
dir, talk HTTP with http.client and WebSocket with Debian's `websockets` package."""

import atexit
import http.client
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import unittest

BINARY = os.environ.get("OKROBOT_BINARY", os.path.join(os.path.dirname(__file__), "../../build/bin/okrobot"))
SOURCE_DIR = os.environ.get("OKROBOT_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "../.."))
SHARED_DIR = os.environ.get("OKROBOT_SHARED_DIR", os.path.join(SOURCE_DIR, "../shared"))


def temp_dir(prefix):
    """A new folder under the temp dir, removed when this process exits however the test ended (a folder left
    per run had filled the disk)."""
    path = tempfile.mkdtemp(prefix=prefix)
    atexit.register(shutil.rmtree, path, True)
    return path


class ServerProcess:
    """One `okrobot serve` process. Use as a context manager or call start()/stop()."""

    def __init__(self, data_dir=None, overrides=(), extra_args=(), env=None):
        self.own_dir = data_dir is None
        self.data_dir = data_dir or tempfile.mkdtemp(prefix="okrobot-it-")
        self.overrides = list(overrides)
        self.extra_args = list(extra_args)
        self.env = env
        self.proc = None
        self.port = None
        self.log_path = os.path.join(self.data_dir, "server.log")

    def start(self, timeout=20):
        args = [BINARY, "serve", "--listen", "127.0.0.1:0", "--data", self.data_dir,
                "--config", os.path.join(SOURCE_DIR, "config/okrobot.yaml")]
        for item in self.overrides:
            args += ["--set", item]
        args += self.extra_args
        env = dict(os.environ)
        env.update(self.env or {})
        log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=log, env=env)
        deadline = time.time() + timeout
        line = b""
        while time.time() < deadline:
            line = self.proc.stdout.readline()
            if line.startswith(b"listening on http://"):
                self.port = int(line.strip().rsplit(b":", 1)[1])
                return self
            if not line and self.proc.poll() is not None:
                break
        raise RuntimeError("server did not start: %r\n%s" % (line, self.log()))

    def log(self):
        try:
            with open(self.log_path, "rb") as f:
                return f.read().decode(errors="replace")[-4000:]
        except OSError:
            return ""

    def stop(self, sig=signal.SIGTERM, timeout=15):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode if self.proc else None

    def kill9(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def cleanup(self):
        self.stop()
        if self.own_dir:
            shutil.rmtree(self.data_dir, ignore_errors=True)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.cleanup()

    # ---- HTTP
    def request(self, method, path, body=None, headers=None, token=None, timeout=30):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        hdrs = dict(headers or {})
        if token:
            hdrs["Authorization"] = "Bearer " + token
        if isinstance(body, (dict, list)):
            body = json.dumps(body).encode()
            hdrs.setdefault("Content-Type", "application/json")
        conn.request(method, path, body=body, headers=hdrs)
        resp = conn.getresponse()
        data = resp.read()
        conn.close()
        return Reply(resp.status, {k.lower(): v for k, v in resp.getheaders()}, data)

    def ws_url(self, path="/api/v1/events"):
        return "ws://127.0.0.1:%d%s" % (self.port, path)


class Reply:
    def __init__(self, status, headers, body):
        self.status = status
        self.headers = headers
        self.body = body

    def json(self):
        return json.loads(self.body)

    def __repr__(self):
        return "Reply(%d, %r)" % (self.status, self.body[:300])


def rss_kib(pid):
    """Resident memory of process `pid` in KiB (Linux /proc)."""
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def wait_scan(server, scan_id, timeout=60, headers=None):
    """Poll GET /api/v1/scans/ID until the scan leaves `indexing`; return its row."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        row = server.request("GET", "/api/v1/scans/" + scan_id, headers=headers).json()
        if row["state"] != "indexing":
            return row
        time.sleep(0.1)
    raise AssertionError("scan %s still indexing" % scan_id)


def zip_bytes(entries):
    """A ZIP file in memory from {name: bytes or str}."""
    import io
    import zipfile
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, content in entries.items():
            z.writestr(name, content)
    return buf.getvalue()


def synth_scan(path, frames=30, seed=3):
    """Write a synthetic home with `okrobot synth` (a real .r3d) to `path`; return `path`."""
    p = subprocess.run([BINARY, "synth", "--seed", str(seed), "--frames", str(frames), "--out", path],
                       capture_output=True, text=True, timeout=300)
    if p.returncode == 3:
        raise unittest.SkipTest("okrobot synth is not implemented in this build")
    if p.returncode != 0:
        raise RuntimeError("synth failed: " + p.stderr)
    return path


BENCH_CACHE = os.environ.get("OKROBOT_BENCH_CACHE", os.path.join(os.path.dirname(BINARY), "..", "bench-cache"))


def bench(what, *args):
    """`okrobot bench WHAT --json --quiet --cache BENCH_CACHE ARGS...` -> its JSON object (the
    synthetic homes and their maps are cached between tests and runs)."""
    out = subprocess.run([BINARY, "bench", what, "--json", "--quiet", "--cache", BENCH_CACHE, *args],
                         capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise AssertionError("bench %s failed (%d): %s" % (what, out.returncode, out.stderr[-3000:]))
    return json.loads(out.stdout)


def require_binary(test):
    if not os.path.exists(BINARY):
        raise unittest.SkipTest("okrobot binary not built at " + BINARY)


def main():
    unittest.main(verbosity=2)


def upload_scan(server, data, name="home.r3d", headers=None, timeout=120):
    """POST a scan file's bytes to /api/v1/scans and wait until it is indexed; return its row."""
    r = server.request("POST", "/api/v1/scans?name=" + name, body=data, headers=headers)
    if r.status != 201:
        raise AssertionError("upload failed: %r" % r)
    return wait_scan(server, r.json()["id"], timeout, headers=headers)


def wait_map(server, map_id, timeout=300, headers=None):
    """Poll GET /api/v1/maps/ID until the map leaves `building`; return its row."""
    deadline = time.time() + timeout
    row = None
    while time.time() < deadline:
        row = server.request("GET", "/api/v1/maps/" + map_id, headers=headers).json()
        if row["state"] != "building":
            return row
        time.sleep(0.1)
    raise AssertionError("map %s still building after %d s: %r" % (map_id, timeout, row))


def decode_png(data):
    """Decode an 8-bit RGB or gray, non-interlaced PNG (what okrobot writes) with zlib only:
    returns (width, height, channels, rows) with rows a list of bytes objects."""
    import struct
    import zlib
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, width = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if zlib.crc32(kind + body) != struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])[0]:
            raise ValueError("bad CRC in " + kind.decode())
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour not in (0, 2) or interlace:
                raise ValueError("unsupported PNG layout")
            channels = 3 if colour == 2 else 1
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = width * channels
    if len(raw) != height * (stride + 1):
        raise ValueError("PNG data is %d bytes, expected %d" % (len(raw), height * (stride + 1)))
    rows, previous = [], bytearray(stride)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - channels] if x >= channels else 0
            b = previous[x]
            c = previous[x - channels] if x >= channels else 0
            if kind == 1:
                line[x] = (line[x] + a) & 255
            elif kind == 2:
                line[x] = (line[x] + b) & 255
            elif kind == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        previous = line
    return width, height, channels, rows
