"""A client of `radloc online --listen`: one request line, one reply line.

When the connection fails before the reply arrives, it reconnects (every
20 ms for up to `retry` seconds) and sends the same line again; the server
answers a repeated measurement with the reply it gave the first time, so
nothing is used twice.
"""

import socket
import time


def parse_address(addr):
    """'HOST:PORT' or a bare port (loopback) as (host, port)."""
    addr = str(addr).strip()
    if addr.lstrip(":").isdigit():
        return "127.0.0.1", int(addr.lstrip(":"))
    host, _, port = addr.rpartition(":")
    return host.strip("[]"), int(port)


class RadlocClient:
    def __init__(self, addr, timeout=2.0, retry=10.0):
        self.host, self.port = parse_address(addr)
        self.timeout = float(timeout)
        self.retry = float(retry)
        self.reconnects = 0
        self._sock = None
        self._file = None

    def _open(self):
        s = socket.create_connection((self.host, self.port), timeout=self.timeout)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = s
        self._file = s.makefile("rb")

    def close(self):
        for c in (self._file, self._sock):
            if c is not None:
                try:
                    c.close()
                except OSError:
                    pass
        self._sock = self._file = None

    def _once(self, line):
        self._sock.sendall(line.encode("utf-8") + b"\n")
        while True:
            reply = self._file.readline()
            if not reply:
                raise ConnectionError("the server closed the connection")
            reply = reply.decode("utf-8").strip()
            if reply:
                return reply

    def exchange(self, line):
        """Sends one request line and returns its reply line."""
        deadline = None
        while True:
            try:
                if self._sock is None:
                    self._open()
                return self._once(line)
            except (OSError, ConnectionError):
                self.close()
                if deadline is None:
                    deadline = time.monotonic() + self.retry
                if time.monotonic() >= deadline:
                    raise
                self.reconnects += 1
                time.sleep(0.02)
