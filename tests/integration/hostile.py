"""Hostile-but-fair client cases against a running `okrobot serve` (issue 8), shared by
test_hardening.py (which asserts each answer) and tests/bench/hardening_soak.py (which replays them
for N rounds and watches crashes, 5xx, RSS and files left behind).

Each case is a function(server, token, scan_bytes) -> list of HTTP statuses seen (101 for a
WebSocket that opened, 0 for "the connection closed without an answer")."""

import io
import json
import socket
import zipfile

from harness import zip_bytes


def raw(server, data, timeout=10, read_all=True):
    """Send raw bytes; return the whole answer (until the server closes or `timeout`)."""
    s = socket.create_connection(("127.0.0.1", server.port), timeout=timeout)
    try:
        s.sendall(data)
        chunks = []
        while True:
            try:
                chunk = s.recv(65536)
            except socket.timeout:
                break
            if not chunk:
                break
            chunks.append(chunk)
            if not read_all:
                break
        return b"".join(chunks)
    finally:
        s.close()


def status_of(answer):
    if not answer.startswith(b"HTTP/1."):
        return 0
    return int(answer.split(b" ", 2)[1])


def body_of(answer):
    return answer.split(b"\r\n\r\n", 1)[1] if b"\r\n\r\n" in answer else b""


def get(path, token=None, extra=b""):
    auth = b"Authorization: Bearer " + token.encode() + b"\r\n" if token else b""
    return b"GET " + path + b" HTTP/1.1\r\nHost: x\r\n" + auth + extra + b"Connection: close\r\n\r\n"




def scan_variant(scan_bytes, metadata_patch=None, extra_entries=None, metadata_text=None):
    """A copy of a real .r3d with its metadata changed and/or entries added."""
    good = zipfile.ZipFile(io.BytesIO(scan_bytes))
    meta = json.loads(good.read("metadata"))
    meta.update(metadata_patch or {})
    entries = {n: good.read(n) for n in good.namelist() if n != "metadata"}
    entries["metadata"] = metadata_text if metadata_text is not None else json.dumps(meta)
    entries.update(extra_entries or {})
    return zip_bytes(entries)


def post_scan(server, token, data, name=b"hostile.r3d"):
    head = (b"POST /api/v1/scans?name=" + name + b" HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " +
            token.encode() + b"\r\nContent-Length: " + str(len(data)).encode() + b"\r\nConnection: close\r\n\r\n")
    return raw(server, head + data, timeout=30)


# ---- the cases -------------------------------------------------------------------------------

def invalid_utf8_requests(server, token, scan_bytes):
    t = token
    answers = [
        raw(server, get(b"/api/v1/%ff")),
        raw(server, get(b"/%ff.png")),
        raw(server, get(b"/api/v1/jobs", extra=b"X-Request-Id: \xff\r\n")),
        raw(server, get(b"/%ff", extra=b"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                                   b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n")),
        raw(server, get(b"/api/v1/jobs?state=%ff", t)),
        raw(server, get(b"/api/v1/jobs?page_token=%ff", t)),
        raw(server, get(b"/api/v1/scans/%ff", t)),
        raw(server, b"POST /api/v1/uploads HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + t.encode() +
            b"\r\nTus-Resumable: 1.0.0\r\nUpload-Length: \xff\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"),
        raw(server, b"POST /api/v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + t.encode() +
            b"\r\nContent-Type: application/json\r\nContent-Length: 3\r\nConnection: close\r\n\r\n\"\xff\""),
    ]
    return [status_of(a) for a in answers], answers


def invalid_utf8_names(server, token, scan_bytes):
    t = token.encode()
    answers = [
        post_scan(server, token, b"not a scan", name=b"%ff"),
        raw(server, b"POST /api/v1/uploads HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + t +
            b"\r\nTus-Resumable: 1.0.0\r\nUpload-Length: 10\r\nUpload-Metadata: filename //4=\r\n"
            b"Content-Length: 0\r\nConnection: close\r\n\r\n"),
    ]
    return [status_of(a) for a in answers], answers


def malformed_http(server, token, scan_bytes):
    answers = [
        raw(server, b"GET\r\n\r\n"),
        raw(server, b"GET / HTTP/9.9\r\nHost: x\r\n\r\n"),
        raw(server, b"POST /api/v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: abc\r\n\r\n"),
        raw(server, b"POST /api/v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nContent-Length: 6\r\n\r\n"),
        raw(server, b"GET /healthz HTTP/1.1\r\nConnection: close\r\n\r\n"),                # no Host
        raw(server, b"GET /healthz HTTP/1.1\r\nHost: a\r\nHost: b\r\nConnection: close\r\n\r\n"),  # two Hosts
        raw(server, get(b"/index.html%00.png")),
        raw(server, get(b"/api/v1/jobs?page_size=1e9", token)),
        raw(server, get(b"/api/v1/jobs?page_size=5abc", token)),
        raw(server, get(b"/api/v1/jobs?page_size=1.9", token)),
        raw(server, get(b"/api/v1/jobs?page_token=nan/x", token)),
    ]
    return [status_of(a) for a in answers], answers


def expect_continue_refused(server, token, scan_bytes):
    """A too-large body with Expect: 100-continue gets 413 first, never 100."""
    t = token.encode()
    answer = raw(server, b"POST /api/v1/scans HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + t +
                 b"\r\nContent-Length: 99999999999999\r\nExpect: 100-continue\r\n\r\n", read_all=False)
    return [status_of(answer)], [answer]


def hostile_scans(server, token, scan_bytes):
    deep = "[" * 200000 + "]" * 200000
    good = zipfile.ZipFile(io.BytesIO(scan_bytes))
    meta_text = good.read("metadata").decode()
    meta = json.loads(meta_text)
    # Replace cameraType's value with a 200k-deep array (the rest of the metadata intact).
    deep_meta = json.dumps(dict(meta, cameraType="__DEEP__")).replace('"__DEEP__"', deep)
    datas = [
        scan_variant(scan_bytes, metadata_text=deep_meta),
        scan_variant(scan_bytes, extra_entries={"rgbd/18446744073709551615.jpg": b"x"}),
        scan_variant(scan_bytes, metadata_patch={"dw": 16384, "dh": 16384}),
        scan_variant(scan_bytes, metadata_patch={"cameraType": "\udcff"}),
    ]
    return [status_of(post_scan(server, token, d)) for d in datas], datas


def post_json(server, token, path, body):
    """POST `body` (bytes, sent as they are) as JSON to `path`."""
    return raw(server, b"POST " + path + b" HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + token.encode() +
               b"\r\nContent-Type: application/json\r\nContent-Length: " + str(len(body)).encode() +
               b"\r\nConnection: close\r\n\r\n" + body)


def hostile_json_bodies(server, token, scan_bytes):
    """Bodies of the wrong shape for the job, alignment, query and plan routes: each a 4xx."""
    deep = b"[" * 100000 + b"]" * 100000
    job = b"/api/v1/jobs"
    align = b"/api/v1/robot/alignment"
    cases = [
        (job, b"[]"),
        (job, b'{"map_id": 5, "pick": "mug", "place": "sink"}'),
        (job, b'{"map_id": "map_nope", "pick": "mug", "place": "sink"}'),
        (job, b'{"map_id": "map_nope", "pick": "' + b"x" * 200000 + b'", "place": "sink"}'),
        (job, b'{"map_id": "map_nope", "pick": ' + deep + b', "place": "sink"}'),
        (job, b'{"map_id": "map_nope", "pick": "mug", "place": "sink", "confirm": {"center": [1e999, 0, 0]}}'),
        (job, b'{"map_id": "map_nope", "pick": "mug", "place": "sink", "confirm": "first"}'),
        (job, b'{"map_id": "map_nope", "pick": "", "place": "sink"}'),
        (align, b'{"map_id": "map_nope", "pose": {"x": "a", "y": 0, "yaw": 0}}'),
        (align, b'{"map_id": "map_nope", "pose": {"x": NaN, "y": 0, "yaw": 0}}'),
        (align, b'{"map_id": "map_nope", "points": [[0, 0]]}'),
        (align, b'{"map_id": "map_nope", "pose": {"x": 1e308, "y": -1e308, "yaw": 1e308}}'),
        (align, deep),
        (b"/api/v1/maps/map_nope/query", b'{"text": 5, "k": -1}'),
        (b"/api/v1/maps/map_nope/query", b'{"text": "mug", "k": 1e12}'),
        (b"/api/v1/maps/map_nope/plan", b'{"pick": {"x": 0}}'),
        (b"/api/v1/maps/%ff/plan", b'{}'),
    ]
    answers = [post_json(server, token, path, body) for path, body in cases]
    return [status_of(a) for a in answers], answers


CASES = [invalid_utf8_requests, invalid_utf8_names, malformed_http, expect_continue_refused, hostile_scans,
         hostile_json_bodies]
