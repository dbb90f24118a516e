"""Waiting for a server the tests started (Ray's dashboard, an S3 server) to listen on 127.0.0.1."""
import socket
import time


def wait_for_port(port: int, timeout_s: float, what: str, process=None, poll_s: float = 0.2) -> None:
    """Until something accepts connections on 127.0.0.1:port; AssertionError naming `what` after timeout_s, or
    at once if `process` (a Popen) has exited."""
    deadline = time.time() + timeout_s
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            assert time.time() < deadline and (process is None or process.poll() is None), f"{what} did not start"
            time.sleep(poll_s)
