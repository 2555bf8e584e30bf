#!/usr/bin/env python3
"""laminad under hostile and careless clients (issue 17), as a user runs it.

    hostile_daemon.py LAMINAD SOURCE_DIR WORK [CASE ...]

The real laminad runs on config/demo.toml (the in-process simulated machine)
with its state and tokens in WORK; clients are raw sockets and http.client
over loopback. Each case prints one line per check and "PASS"/"FAIL" lines;
the exit status is the number of failures (0: all passed). Cases:

  request_kill   a chunked request whose trailer holds a 70,000-byte field
                 (Beast throws std::length_error), 40 kB of trailer, a 70 kB
                 header field, Transfer-Encoding: xchunked
  lockout        64 viewer WebSockets, 160 idle connections without a token,
                 a reconnecting slowloris of 200 connections at 1 byte/s:
                 the operator's status, scan/pause, scan/abort, machine/stop
                 always answer
  racing_starts  N simultaneous POST /api/v1/scan (N = 2, 4, 8): exactly one
                 202, the others 409 at once, one scan folder each round, no
                 scan that starts by itself after the abort
  start_after_done   POST /api/v1/scan the moment the status says done: 202
  restart        a finished scan is served after a restart (status, mesh, report)
  fault_abort    a device fault, and a fault after the scan (its results could
                 not be written), are aborted and their results written
  messages       one "plan refused:" prefix; a 1 MB unknown key is not echoed whole
"""
import hashlib
import http.client
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

LAMINAD, SOURCE, WORK = sys.argv[1:4]
CASES = sys.argv[4:]
OPERATOR, VIEWER = "operator-" + os.urandom(8).hex(), "viewer-" + os.urandom(8).hex()
failures = 0


def check(ok, what):
    global failures
    print(("PASS: " if ok else "FAIL: ") + what, flush=True)
    if not ok:
        failures += 1
    return ok


def write_tokens():
    with open(os.path.join(WORK, "tokens"), "w") as f:
        for role, token in (("operator", OPERATOR), ("viewer", VIEWER)):
            f.write("%s %s\n" % (role, hashlib.sha256(token.encode()).hexdigest()))


class Daemon:
    """laminad --config (made from demo.toml with `keys`) as a service."""

    def __init__(self, name, keys, state=None):
        self.name = name
        self.state = state or os.path.join(WORK, "state-" + name)
        self.config = os.path.join(WORK, name + ".toml")
        overrides = ['daemon.listen="127.0.0.1:0"', 'daemon.state_dir="%s"' % self.state,
                     'auth.tokens_file="%s"' % os.path.join(WORK, "tokens"), 'daemon.log_level="info"'] + keys
        subprocess.run([sys.executable, os.path.join(SOURCE, "tests/scenarios/e2e_config.py"),
                        os.path.join(SOURCE, "config/demo.toml"), self.config] + overrides, check=True)
        self.start()

    def start(self):
        self.log_path = os.path.join(WORK, "%s-%d.log" % (self.name, int(time.time() * 1000)))
        self.log = open(self.log_path, "wb")
        self.proc = subprocess.Popen([LAMINAD, "--config", self.config], stdout=self.log, stderr=subprocess.STDOUT)
        self.port = None
        for _ in range(1200):  # an ASan start on a loaded machine
            m = re.search(rb"serving the API on http://127\.0\.0\.1:(\d+)", open(self.log_path, "rb").read())
            if m:
                self.port = int(m.group(1))
                break
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        if not self.port:
            sys.exit("laminad did not serve:\n" + open(self.log_path, errors="replace").read()[-2000:])

    def alive(self):
        return self.proc.poll() is None

    def stop(self):
        if self.alive():
            self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = "killed after 60 s"
        self.log.close()
        text = open(self.log_path, errors="replace").read()
        check(code == 0, "%s: laminad exited %s after SIGTERM" % (self.name, code))
        report = re.findall(r"(ERROR: (?:Address|Leak)Sanitizer.*|runtime error:.*|terminate called.*)", text)
        check(not report, "%s: no sanitizer report or terminate in its log %s" % (self.name, report[:3]))

    def request(self, method, path, body=None, token=OPERATOR, timeout=10, headers=None):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        h = dict(headers or {})
        if token:
            h["Authorization"] = "Bearer " + token
        if body is not None and not isinstance(body, (bytes, str)):
            body = json.dumps(body)
        conn.request(method, path, body=body, headers=h)
        r = conn.getresponse()
        data = r.read()
        conn.close()
        return r.status, dict((k.lower(), v) for k, v in r.getheaders()), data

    def status(self, token=OPERATOR, timeout=10):
        code, _, data = self.request("GET", "/api/v1/status", token=token, timeout=timeout)
        return json.loads(data) if code == 200 else {"http": code}

    def wait_state(self, states, seconds):
        until = time.time() + seconds
        while time.time() < until:
            s = self.status()
            if s.get("state") in states:
                return s
            time.sleep(0.05)
        return self.status()

    def raw(self, data, timeout=10):
        """Sends `data` on a fresh connection; what came back until the close."""
        s = socket.create_connection(("127.0.0.1", self.port), timeout=timeout)
        try:
            s.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            pass
        out = b""
        try:
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                out += chunk
        except (socket.timeout, ConnectionResetError):
            pass
        s.close()
        return out


def first_line(reply):
    return reply.split(b"\r\n", 1)[0].decode(errors="replace")


# ---------------------------------------------------------------- request_kill
def case_request_kill():
    pad = b"a" * 70000
    for keys in ([], ["http.max_header_bytes=262144"]):
        d = Daemon("kill" + ("-256k" if keys else ""), keys)
        limit = "max_header_bytes %s" % ("262144" if keys else "16384 (default)")
        r = d.raw(b"POST /x HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n0\r\nX-Pad: " +
                  pad + b"\r\n\r\n")
        check(first_line(r).startswith("HTTP/1.1 431"), "%s: a 70,000-byte trailer field, no token: %r" % (limit, first_line(r)))
        check(d.alive(), "%s: laminad is still running after it" % limit)
        r = d.raw(b"GET / HTTP/1.1\r\nHost: x\r\nX-Pad: " + pad + b"\r\n\r\n")
        check(first_line(r).startswith("HTTP/1.1 431"), "%s: a 70,000-byte header field: %r" % (limit, first_line(r)))
        trailer = b"".join(b"X-T%d: %s\r\n" % (i, b"b" * 1000) for i in range(40 if not keys else 300))
        r = d.raw(b"POST /api/v1/scan HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + OPERATOR.encode() +
                  b"\r\nTransfer-Encoding: chunked\r\n\r\ne\r\n{\"levels\": 12}\r\n0\r\n" + trailer + b"\r\n")
        check(first_line(r).startswith("HTTP/1.1 431"),
              "%s: a start with a %d kB trailer: %r" % (limit, len(trailer) // 1000, first_line(r)))
        check(d.status().get("state") == "idle", "%s: ... and no scan started" % limit)
        for coding in (b"xchunked", b"gzip, chunked"):
            r = d.raw(b"POST /api/v1/scan HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + OPERATOR.encode() +
                      b"\r\nTransfer-Encoding: " + coding + b"\r\n\r\ne\r\n{\"levels\": 12}\r\n0\r\n\r\n")
            check(first_line(r).startswith("HTTP/1.1 400"), "%s: Transfer-Encoding: %s: %r" % (limit, coding.decode(), first_line(r)))
        check(d.status().get("state") == "idle", "%s: no scan started by any of them" % limit)
        d.stop()


# ---------------------------------------------------------------- lockout
def websocket(port, token):
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(("GET /api/v1/events HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
               "Authorization: Bearer %s\r\n\r\n" % token).encode())
    reply = b""
    while b"\r\n\r\n" not in reply:
        chunk = s.recv(4096)
        if not chunk:
            break
        reply += chunk
    return s, first_line(reply)


class Slowloris(threading.Thread):
    """`count` connections sending a never-ending header at 1 byte/s, each reopened when closed."""

    def __init__(self, port, count):
        super().__init__(daemon=True)
        self.port, self.count, self.stop, self.reconnects = port, count, False, 0
        self.start()

    def run(self):
        header = b"GET /api/v1/status HTTP/1.1\r\nHost: x\r\nX-Pad: " + b"a" * 4000
        socks, sent, tick = [None] * self.count, [0] * self.count, time.time()
        while not self.stop:
            send_now = time.time() >= tick
            if send_now:
                tick += 1
            for i in range(self.count):
                s = socks[i]
                if s is not None:
                    try:
                        if s.recv(1, socket.MSG_DONTWAIT) == b"":
                            raise ConnectionResetError
                    except BlockingIOError:
                        pass
                    except OSError:
                        s.close()
                        socks[i] = s = None
                if s is None:
                    try:
                        s = socket.create_connection(("127.0.0.1", self.port), timeout=2)
                    except OSError:
                        continue
                    socks[i], sent[i] = s, 0
                    self.reconnects += 1
                if send_now or sent[i] == 0:
                    try:
                        s.sendall(header[sent[i] % len(header):][:1])
                        sent[i] += 1
                    except OSError:
                        s.close()
                        socks[i] = None
            time.sleep(0.1)
        for s in socks:
            if s:
                s.close()


def operator_calls(d, what):
    """status, scan/pause, machine/stop, scan/abort: none may be refused for capacity."""
    codes = []
    began = time.time()
    for method, path in (("GET", "/api/v1/status"), ("POST", "/api/v1/scan/pause"), ("POST", "/api/v1/machine/stop"),
                         ("POST", "/api/v1/scan/abort")):
        try:
            codes.append(d.request(method, path, timeout=3)[0])
        except OSError as e:
            codes.append(str(e))
    ok = codes[0] == 200 and all(c in (200, 409) for c in codes[1:])
    check(ok, "%s: operator status, pause, stop, abort answered %s in %.2f s" % (what, codes, time.time() - began))


def case_lockout():
    # All clients share 127.0.0.1: the per-address limit is raised to the
    # viewer budget so that 64 viewer WebSockets fill it (the case).
    d = Daemon("lockout", ['sim.time_scale=20', 'http.max_connections_per_address=64'])
    code, _, body = d.request("POST", "/api/v1/scan")
    check(code == 202, "a scan to stop: %d %s" % (code, body[:80]))
    watchers, refused = [], []
    for _ in range(65):
        s, line = websocket(d.port, VIEWER)
        (watchers if line.startswith("HTTP/1.1 101") else refused).append((s, line))
    check(len(watchers) == 64 and len(refused) == 1 and refused[0][1].startswith("HTTP/1.1 503"),
          "65 viewer WebSockets: %d open, the others refused %s (max_connections = 64)" %
          (len(watchers), [l for _, l in refused]))
    operator_calls(d, "64 viewer WebSockets open")
    s, line = websocket(d.port, OPERATOR)
    check(line.startswith("HTTP/1.1 101"), "an operator's WebSocket meanwhile: %r" % line)
    for s, _ in watchers + refused + [(s, line)]:
        s.close()
    d.request("POST", "/api/v1/scan")  # a scan to stop again (the abort above ended it)

    idle = [socket.create_connection(("127.0.0.1", d.port)) for _ in range(160)]
    time.sleep(0.3)
    operator_calls(d, "160 idle connections without a token")
    code = d.request("GET", "/api/v1/status", token=VIEWER, timeout=3)[0]
    check(code == 200, "... and a viewer's status: %d" % code)
    for s in idle:
        s.close()

    d.request("POST", "/api/v1/scan")
    attack = Slowloris(d.port, 200)
    time.sleep(2)
    asked = answered = 0
    slowest = 0.0
    until = time.time() + 8
    while time.time() < until:
        began = time.time()
        asked += 1
        try:
            answered += d.request("GET", "/api/v1/status", timeout=3)[0] == 200
        except OSError:
            pass
        slowest = max(slowest, time.time() - began)
        time.sleep(0.1)
    operator_calls(d, "a reconnecting slowloris of 200 connections")
    attack.stop = True
    attack.join()
    check(answered == asked and slowest < 2,
          "slowloris of 200 connections at 1 byte/s (%d reconnects): %d of %d status calls answered, slowest %.2f s" %
          (attack.reconnects, answered, asked, slowest))
    check(d.alive(), "laminad still runs")
    d.stop()


# ---------------------------------------------------------------- racing_starts
def simultaneous(port, requests):
    """Sends each request but its last byte, then all last bytes at once; (status, seconds) per request."""
    socks = []
    for r in requests:
        s = socket.create_connection(("127.0.0.1", port), timeout=20)
        s.sendall(r[:-1])
        socks.append(s)
    time.sleep(0.3)
    began = time.time()
    for s, r in zip(socks, requests):
        s.sendall(r[-1:])
    results = [None] * len(socks)

    def read(i, s):
        data = b""
        try:
            while b"\r\n\r\n" not in data:
                chunk = s.recv(4096)
                if not chunk:
                    break
                data += chunk
        except OSError:
            pass
        line = first_line(data)
        results[i] = (int(line.split()[1]) if line.startswith("HTTP/1.1 ") else line or "no answer", time.time() - began)
        s.close()

    threads = [threading.Thread(target=read, args=(i, s)) for i, s in enumerate(socks)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


def case_racing_starts():
    d = Daemon("race", ['sim.time_scale=20'])
    start = ("POST /api/v1/scan HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\nContent-Length: 0\r\n"
             "Connection: close\r\n\r\n" % OPERATOR).encode()
    rounds = 0
    for n, times in ((2, 5), (4, 3), (8, 3)):
        for r in range(times):
            rounds += 1
            results = simultaneous(d.port, [start] * n)
            codes = sorted(str(c) for c, _ in results)
            slowest = max(t for _, t in results)
            check(codes == ["202"] + ["409"] * (n - 1) and slowest < 2,
                  "%d simultaneous starts, round %d: %s, the last answered after %.2f s" % (n, r + 1, codes, slowest))
            winner = d.status()
            code = d.request("POST", "/api/v1/scan/abort")[0]
            ended = d.wait_state(("aborted",), 30)
            check(code == 200 and ended.get("state") == "aborted", "... abort answered %d, state %s" % (code, ended.get("state")))
            time.sleep(1.0)
            after = d.status()
            check(after.get("state") == "aborted" and after.get("scan_id") == winner.get("scan_id"),
                  "... 1 s later no scan has started by itself (state %s, scan %s)" % (after.get("state"), after.get("scan_id")))
    folders = [f for f in os.listdir(d.state) if os.path.isdir(os.path.join(d.state, f))]
    check(len(folders) == rounds, "%d rounds made %d scan folders" % (rounds, len(folders)))
    check(d.alive(), "laminad still runs")
    d.stop()


# ---------------------------------------------------------------- start_after_done
def case_start_after_done():
    d = Daemon("done", ['sim.time_scale=0'])
    conflicts = []
    for r in range(8):
        code, _, body = d.request("POST", "/api/v1/scan", {"levels": 3})
        if code != 202:
            check(False, "round %d: the scan did not start: %d %s" % (r, code, body[:100]))
            continue
        while d.status().get("state") != "done":
            pass
        code, _, body = d.request("POST", "/api/v1/scan", {"levels": 3})
        if code != 202:
            conflicts.append((code, body[:80]))
        d.wait_state(("done",), 60)
    check(not conflicts, "a start the moment the status says done, 8 rounds: refused %d times %s" % (len(conflicts), conflicts[:2]))
    d.stop()


# ---------------------------------------------------------------- restart
def case_restart():
    d = Daemon("restart", ['sim.time_scale=0'])
    code = d.request("POST", "/api/v1/scan", {"levels": 6})[0]
    done = d.wait_state(("done",), 120)
    check(code == 202 and done.get("state") == "done", "a scan to finish: %d, %s" % (code, done.get("state")))
    before = {fmt: d.request("GET", "/api/v1/mesh?format=" + fmt) for fmt in ("ply", "stl", "obj", "off")}
    report_before = json.loads(d.request("GET", "/api/v1/report")[2])
    d.stop()
    d.start()
    after = d.status()
    # The mesh is served from mesh.ply (float coordinates): OBJ and OFF text
    # re-encoded from it differ from the doubles the scan printed, so the
    # restored mesh is a new revision.
    check(after.get("state") == "done" and after.get("scan_id") == done.get("scan_id") and
          after.get("levels_done") == done.get("levels_done") and after.get("hits") == done.get("hits") and
          after.get("mesh_revision") == done.get("mesh_revision", 0) + 1,
          "after a restart the status is the finished scan's: %s" %
          {k: after.get(k) for k in ("state", "scan_id", "levels_done", "hits", "mesh_revision")})
    for fmt, (code, headers, body) in before.items():
        code2, headers2, body2 = d.request("GET", "/api/v1/mesh?format=" + fmt)
        same = body2 == body if fmt == "ply" else len(body2) > 0  # STL normals, OBJ and OFF text: from floats
        check(code == 200 and code2 == 200 and same and headers2.get("etag") != headers.get("etag"),
              "after a restart GET /mesh?format=%s: %d, %d bytes (before %d%s), ETag %s (before %s)" %
              (fmt, code2, len(body2), len(body), ", the same bytes" if body2 == body else "",
               headers2.get("etag"), headers.get("etag")))
    code, _, body = d.request("GET", "/api/v1/report")
    check(code == 200 and json.loads(body) == report_before, "after a restart GET /report is the scan's report: %d" % code)
    etag = d.request("GET", "/api/v1/mesh?format=ply")[1].get("etag", "")
    code, _, _ = d.request("GET", "/api/v1/mesh?format=ply", headers={"If-None-Match": etag})
    check(code == 304, "after a restart its ETag gives 304: %d" % code)
    code = d.request("POST", "/api/v1/scan", {"levels": 3})[0]
    nxt = d.wait_state(("done",), 120)
    check(code == 202 and nxt.get("scan_id") != done.get("scan_id") and nxt.get("mesh_revision", 0) > done.get("mesh_revision", 0),
          "a new scan after it takes over, its revisions above the old (%s > %s)" %
          (nxt.get("mesh_revision"), done.get("mesh_revision")))
    d.stop()


# ---------------------------------------------------------------- fault_abort
def case_fault_abort():
    # A box wider than the search region: every probe move is blocked, a device-side fault.
    d = Daemon("fault", ['sim.object="box:120,120,40"', 'scan.region_min=[130, 130]', 'scan.region_max=[170, 170]'])
    code = d.request("POST", "/api/v1/scan")[0]
    s = d.wait_state(("fault", "done"), 120)
    check(code == 202 and s.get("state") == "fault", "a scan that faults: %d, %s (%s)" % (code, s.get("state"), s.get("fault_reason", "")[:80]))
    code, _, body = d.request("POST", "/api/v1/scan/abort")
    s = d.wait_state(("aborted",), 30)
    folder = os.path.join(d.state, s.get("scan_id", "?"))
    report = os.path.join(folder, "report.json")
    check(code == 200 and s.get("state") == "aborted", "abort in the fault state: %d %s, state %s" % (code, body[:60], s.get("state")))
    # The status says aborted as the scan's thread starts to write its results
    # (report.json then says aborted too): they are on disk a moment later.
    until = time.time() + 10
    while time.time() < until and not (os.path.exists(report) and os.path.exists(os.path.join(folder, "mesh.ply"))):
        time.sleep(0.05)
    time.sleep(0.2)
    check(os.path.exists(report) and json.load(open(report)).get("state") == "aborted",
          "... and the aborted scan's report.json is written in %s" % folder)
    d.stop()

    # A fault after the scan: its results cannot be written (report.json is a folder).
    d = Daemon("fault-results", ['sim.time_scale=0', 'scan.z_min=1.0', 'scan.z_max=79.0'])
    code, _, body = d.request("POST", "/api/v1/scan", {"levels": 40})
    scan_id = json.loads(body).get("scan_id", "?") if code == 202 else "?"
    blocker = os.path.join(d.state, scan_id, "report.json", "in-the-way")
    os.makedirs(blocker, exist_ok=True)
    s = d.wait_state(("fault",), 180)  # "done" for a moment first, while it writes the results
    check(s.get("state") == "fault" and "cannot write the results" in s.get("fault_reason", ""),
          "a scan whose results cannot be written ends in fault: %s (%s)" % (s.get("state"), s.get("fault_reason", "")[:100]))
    shutil.rmtree(os.path.join(d.state, scan_id, "report.json"))
    code, _, body = d.request("POST", "/api/v1/scan/abort")
    s = d.status()
    report = os.path.join(d.state, scan_id, "report.json")
    check(code == 200 and s.get("state") == "aborted", "abort after that fault: %d %s, state %s" % (code, body[:80], s.get("state")))
    check(os.path.isfile(report) and os.path.isfile(os.path.join(d.state, scan_id, "mesh.ply")),
          "... and its mesh.ply and report.json are written")
    d.stop()


# ---------------------------------------------------------------- messages
def case_messages():
    d = Daemon("messages", [])
    code, _, body = d.request("POST", "/api/v1/scan", {"z_max": 250, "levels": 3})
    message = json.loads(body).get("message", "") if body else ""
    check(code == 422 and message.count("plan refused") <= 1 and "lies outside the envelope" in message, "a plan outside the envelope: %d %r" % (code, message[:120]))
    key = "k" * 1_000_000
    for path in ("/api/v1/scan", "/api/v1/scan/abort"):
        code, _, body = d.request("POST", path, '{"%s": 1}' % key)
        check(code == 400 and len(body) < 2000, "POST %s with a 1 MB unknown key: %d, a %d-byte answer" % (path, code, len(body)))
    d.stop()


def main():
    write_tokens()
    cases = {name[5:]: f for name, f in globals().items() if name.startswith("case_")}
    for name in CASES or list(cases):
        if name not in cases:
            sys.exit("unknown case %s (%s)" % (name, ", ".join(cases)))
        print("== %s" % name, flush=True)
        began = time.time()
        cases[name]()
        print("   (%.1f s)" % (time.time() - began), flush=True)
    print("%d failure(s)" % failures)
    sys.exit(min(failures, 100))


main()
