"""1 GiB through tus, interrupted twice (a dropped connection, then kill -9 of the server), then
completed; checks the SHA-256 of the stored file and reports the server's RSS growth.
Not part of ctest (it writes 2 GiB to disk). Run: /usr/bin/python3 tests/bench/upload_soak.py [MiB]"""

import hashlib
import os
import socket
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "../integration"))
import harness  # noqa: E402

TUS = {"Tus-Resumable": "1.0.0"}
CHUNK = 1 << 20


def block(i):
    return hashlib.sha256(str(i).encode()).digest() * (CHUNK // 32)


def stream_patch(server, location, offset, total, stop_at=None):
    """PATCH from `offset` to the end over a raw socket; stop (drop) after `stop_at` bytes."""
    sock = socket.create_connection(("127.0.0.1", server.port))
    sock.sendall(("PATCH %s HTTP/1.1\r\nHost: x\r\nTus-Resumable: 1.0.0\r\nUpload-Offset: %d\r\n"
                  "Content-Type: application/offset+octet-stream\r\nContent-Length: %d\r\n\r\n"
                  % (location, offset, total - offset)).encode())
    sent = offset
    peak = 0
    while sent < total:
        if stop_at is not None and sent >= stop_at:
            sock.close()
            return sent, peak
        i = sent // CHUNK
        data = block(i)[sent - i * CHUNK:]
        sock.sendall(data)
        sent += len(data)
        if i % 64 == 0:
            peak = max(peak, harness.rss_kib(server.proc.pid))
    reply = sock.recv(4096).decode()
    sock.close()
    return reply, peak


def main():
    mib = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
    total = mib * CHUNK
    data_dir = harness.temp_dir("okrobot-soak-")
    server = harness.ServerProcess(data_dir=data_dir).start()
    time.sleep(0.5)
    base = harness.rss_kib(server.proc.pid)
    r = server.request("POST", "/api/v1/uploads", headers=dict(TUS, **{"Upload-Length": str(total)}))
    location = r.headers["location"]
    t0 = time.time()
    _, peak1 = stream_patch(server, location, 0, total, stop_at=total // 3)
    time.sleep(0.5)
    offset = int(server.request("HEAD", location, headers=TUS).headers["upload-offset"])
    print("dropped connection at %d MiB, server offset %d MiB" % (total // 3 // CHUNK, offset // CHUNK))
    _, peak2 = stream_patch(server, location, offset, total, stop_at=2 * total // 3)
    time.sleep(0.2)
    server.kill9()
    server.start()
    base2 = harness.rss_kib(server.proc.pid)
    offset = int(server.request("HEAD", location, headers=TUS).headers["upload-offset"])
    print("killed the server (kill -9) near %d MiB, offset after restart %d MiB" % (2 * total // 3 // CHUNK, offset // CHUNK))
    reply, peak3 = stream_patch(server, location, offset, total)
    elapsed = time.time() - t0
    assert " 204 " in reply.split("\r\n")[0], reply
    scan_id = [l.split(":", 1)[1].strip() for l in reply.split("\r\n") if l.lower().startswith("x-scan-id")][0]
    expected = hashlib.sha256()
    for i in range(total // CHUNK):
        expected.update(block(i))
    got = hashlib.sha256()
    with open(os.path.join(data_dir, "scans", scan_id + ".r3d"), "rb") as f:
        for piece in iter(lambda: f.read(1 << 22), b""):
            got.update(piece)
    ok = got.hexdigest() == expected.hexdigest()
    growth = max(peak1 - base, peak2 - base, peak3 - base2) / 1024
    print("uploaded %d MiB in %.1f s (%.0f MiB/s incl. restarts); sha256 %s; peak RSS growth %.1f MiB"
          % (mib, elapsed, mib / elapsed, "matches" if ok else "MISMATCH", growth))
    server.cleanup()
    sys.exit(0 if ok and growth < 64 else 1)


if __name__ == "__main__":
    main()
