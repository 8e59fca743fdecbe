"""Tests of the protocol client against a fake server on 127.0.0.1:0 (and
against the real `radloc online` when RADLOC_BIN names the binary)."""

import json
import os
import socket
import subprocess
import threading
import unittest

from radloc_bridge.client import RadlocClient, parse_address
from radloc_bridge.translate import ESTIMATE_LINE, STOP_LINE, measurement_line, parse_reply


class FakeServer:
    """Answers each line with {"type":"echo","line":...}; drops the first
    connection after `drop_after` lines without replying to the last."""

    def __init__(self, drop_after=None):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.addr = "127.0.0.1:%d" % self.sock.getsockname()[1]
        self.drop_after = drop_after
        self.received = []
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        first = True
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with conn, conn.makefile("rb") as f:
                n = 0
                for raw in f:
                    line = raw.decode().strip()
                    self.received.append(line)
                    n += 1
                    if first and self.drop_after is not None and n > self.drop_after:
                        break
                    conn.sendall((json.dumps({"type": "echo", "line": line}) + "\n").encode())
                    if line == STOP_LINE:
                        return
            first = False

    def close(self):
        self.sock.close()


class Client(unittest.TestCase):
    def test_addresses(self):
        self.assertEqual(parse_address("7878"), ("127.0.0.1", 7878))
        self.assertEqual(parse_address(":7878"), ("127.0.0.1", 7878))
        self.assertEqual(parse_address("10.0.0.2:9000"), ("10.0.0.2", 9000))
        self.assertEqual(parse_address("[::1]:9000"), ("::1", 9000))

    def test_request_reply(self):
        s = FakeServer()
        c = RadlocClient(s.addr, timeout=5.0)
        line = measurement_line(0.0, 1.0, 2.0, 0.5, 600.0)
        self.assertEqual(json.loads(c.exchange(line))["line"], line)
        self.assertEqual(json.loads(c.exchange(STOP_LINE))["line"], STOP_LINE)
        c.close()
        s.close()

    def test_reconnects_and_resends(self):
        s = FakeServer(drop_after=2)
        c = RadlocClient(s.addr, timeout=5.0, retry=5.0)
        for k in range(4):
            line = measurement_line(float(k), 1.0, 2.0, 0.5, 600.0)
            self.assertEqual(json.loads(c.exchange(line))["line"], line)
        self.assertEqual(c.reconnects, 1)
        # The third line was sent twice: once lost, once answered.
        self.assertEqual(s.received.count(measurement_line(2.0, 1.0, 2.0, 0.5, 600.0)), 2)
        c.close()
        s.close()

    def test_gives_up_after_retry(self):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()  # nothing listens there now
        c = RadlocClient("127.0.0.1:%d" % port, timeout=0.5, retry=0.2)
        with self.assertRaises(OSError):
            c.exchange(ESTIMATE_LINE)


@unittest.skipUnless(os.environ.get("RADLOC_BIN"), "set RADLOC_BIN to the radloc binary to run")
class AgainstRadloc(unittest.TestCase):
    def test_a_few_measurements(self):
        p = subprocess.Popen(
            [os.environ["RADLOC_BIN"], "online", "--listen", "127.0.0.1:0", "--set", "filter.particles=500"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            addr = None
            for l in p.stderr:
                if "listening on" in l:
                    addr = l.rsplit(" ", 1)[1].strip()
                    break
            c = RadlocClient(addr, timeout=10.0)
            r = parse_reply(c.exchange(measurement_line(0.0, 5.0, 5.0, 0.3, 612.0)))
            self.assertEqual(r["type"], "command")
            self.assertEqual(r["iteration"], 1)
            r = parse_reply(c.exchange(measurement_line(1.0, 5.0, 5.0, 0.3, -1.0)))
            self.assertEqual(r["type"], "error")
            r = parse_reply(c.exchange(ESTIMATE_LINE))
            self.assertEqual((r["type"], r["iteration"]), ("estimate", 1))
            r = parse_reply(c.exchange(STOP_LINE))
            self.assertEqual(r["type"], "summary")
            self.assertEqual(p.wait(timeout=30), 0)
        finally:
            p.kill()
            p.wait()


if __name__ == "__main__":
    unittest.main()
