"""Rerun's web viewer and gRPC proxy on 127.0.0.1: a child ``rerun`` process behind a
small front that adds a content security policy.

The SDK's own ``serve_grpc`` / ``serve_web_viewer`` listen on every interface (0.0.0.0,
measured with rerun-sdk 0.41) and take no address, so the project runs the ``rerun``
executable of the same wheel with ``--bind 127.0.0.1`` (both of its ports the kernel's
choice) and streams the recording into its gRPC proxy, which keeps what it received for
browsers that open the page later. The address printed is the front's (``--port``), with
the proxy's URL in its query.

No telemetry, measured with 0.41:
- the native ``rerun`` records usage data unless the variable ``CI`` is set (or the user
  ran ``rerun analytics disable``); it does not read ``RERUN_ANALYTICS``, which is set as
  well (the name the project's notes give). ``analytics_env`` is the environment of every
  Rerun child; the SDK in this process records nothing (``quiet_sdk`` still sets the same).
- the web viewer, in the browser, posts usage data to Rerun's server (``tel.rerun.io``),
  asks GitHub for the latest release and app.rerun.io for examples, and has no option to
  stop it. The front serves its pages with ``CSP``: the browser itself refuses every
  connection that is not to this viewer (its page and its gRPC proxy on 127.0.0.1).
"""

from __future__ import annotations

import http.client
import http.server
import os
import re
import subprocess
import sys
import threading
import time
import urllib.parse
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..processes import die_with_parent

#: Set for Rerun, in this process (before the SDK is imported) and in its children.
NO_TELEMETRY = {"RERUN_ANALYTICS": "0", "CI": "1", "TELEMETRY_ENABLED": "false"}
#: Never passed on: it turns Rerun's analytics on whatever else says.
FORCING = ("FORCE_RERUN_ANALYTICS",)
#: How long the child may take to listen (it starts in well under a second here).
START_TIMEOUT_S = 30.0

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_GRPC = re.compile(r"Listening for gRPC connections on 127\.0\.0\.1:(\d+)")
_WEB = re.compile(r"Hosting a web-viewer at http://127\.0\.0\.1:(\d+)")


class ViewerError(OSError):
    """The viewer could not be started (one line: why; the CLI's exit 2 for OS errors)."""


def analytics_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this process's environment) with Rerun's telemetry off."""
    env = {k: v for k, v in (os.environ if base is None else base).items()
           if k not in FORCING}
    env.update(NO_TELEMETRY)
    return env


def quiet_sdk() -> None:
    """Rerun's telemetry off in this process; call before ``import rerun``. ``CI`` is left
    alone here (it changes other tools' behaviour; the SDK records no analytics anyway)."""
    for k in FORCING:
        os.environ.pop(k, None)
    os.environ["RERUN_ANALYTICS"] = NO_TELEMETRY["RERUN_ANALYTICS"]
    os.environ["TELEMETRY_ENABLED"] = NO_TELEMETRY["TELEMETRY_ENABLED"]


def _die_with_parent() -> None:
    """In the child: be sent SIGTERM if this process dies without closing it (Linux)."""
    import signal

    die_with_parent(signal.SIGTERM)


def rerun_executable() -> Path:
    """The ``rerun`` program of the installed rerun-sdk wheel (the same version as the SDK)."""
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin:
        exe = Path(spec.origin).with_name("rerun")
        if exe.is_file() and os.access(exe, os.X_OK):
            return exe
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file():
        return beside
    raise ViewerError("the rerun program of rerun-sdk is missing (reinstall: "
                      "pip install 'crawler_ros[view]')")


#: What the viewer's page may do: its own files, WebAssembly, and talk to its gRPC proxy.
CSP = ("default-src 'none'; script-src 'self' 'unsafe-inline' 'wasm-unsafe-eval'; "
       "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
       "worker-src 'self' blob:; connect-src 'self' {grpc}; base-uri 'none'; "
       "form-action 'none'; frame-ancestors 'none'")
#: Response headers of the child's that the front passes on (the rest are hop-by-hop or
#: replaced).
PASSED = ("content-type", "content-length", "content-encoding", "last-modified", "etag",
          "rerun-final-length")


class _Front(http.server.ThreadingHTTPServer):
    daemon_threads = True
    upstream_port = 0
    csp = ""
    hosts: frozenset[str] = frozenset()
    served: list[str]


class _FrontHandler(http.server.BaseHTTPRequestHandler):
    """GET and HEAD of the web viewer's files, from the child, with the policy added."""

    server: _Front
    protocol_version = "HTTP/1.0"  # one response per connection: no length needed

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        self._forward(body=True)

    def do_HEAD(self) -> None:  # noqa: N802
        self._forward(body=False)

    def _forward(self, body: bool) -> None:
        if self.headers.get("Host", "") not in self.server.hosts:
            self.send_error(403, "wrong host")  # a page of another site, rebound to here
            return
        if not self.path.startswith("/") or len(self.path) > 4096:
            self.send_error(400)
            return
        up = http.client.HTTPConnection("127.0.0.1", self.server.upstream_port, timeout=30)
        try:
            up.request(self.command, self.path)
            resp = up.getresponse()
            self.send_response(resp.status)
            for k, v in resp.getheaders():
                if k.lower() in PASSED:
                    self.send_header(k, v)
            self.send_header("Content-Security-Policy", self.server.csp)
            self.send_header("X-Content-Type-Options", "nosniff")
            self.send_header("Referrer-Policy", "no-referrer")
            self.end_headers()
            if resp.status == 200:
                self.server.served.append(self.path.split("?", 1)[0])
            while body and (block := resp.read(1 << 16)):
                self.wfile.write(block)
        except (OSError, http.client.HTTPException):
            return  # the browser or the child went away mid-response: nothing to tell
        finally:
            up.close()

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - base's name
        pass  # the page's requests are not the user's business


class ViewerServer:
    """A running viewer on 127.0.0.1: ``url`` to open in a browser, ``grpc_url`` to log to.
    ``close()`` (or leaving the ``with`` block) ends it."""

    def __init__(self, port: int = 0, memory_limit: str = "1GiB") -> None:
        if not 0 <= port <= 65535:
            raise ValueError(f"port must be 0 to 65535, got {port}")
        try:  # first the front: a port in use is the user's to fix, before anything runs
            self.front = _Front(("127.0.0.1", port), _FrontHandler)
        except OSError as e:
            raise ViewerError(f"cannot listen on 127.0.0.1:{port} ({e.strerror or e}); "
                              "choose another port with --port") from None
        self.front.served = []
        self.port = self.front.server_address[1]
        cmd = [str(rerun_executable()), "--serve-web", "--bind", "127.0.0.1", "--port", "0",
               "--web-viewer-port", "0", "--server-memory-limit", memory_limit]
        self.lines: deque[str] = deque(maxlen=50)  # the child's last words, for errors
        self._seen = threading.Condition()
        self.grpc_port = self.web_port = 0
        self._front_thread: threading.Thread | None = None
        try:
            self.proc = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, text=True, errors="replace", env=analytics_env(),
                start_new_session=True,  # a Ctrl-C is ours to handle, not the child's
                preexec_fn=_die_with_parent)
        except BaseException:
            self.front.server_close()
            raise
        self._reader = threading.Thread(target=self._read, daemon=True, name="rerun-output")
        self._reader.start()
        try:
            self._wait_listening()
        except BaseException:
            self.close()
            raise
        self.front.upstream_port = self.web_port
        self.front.csp = CSP.format(grpc=f"http://127.0.0.1:{self.grpc_port}")
        self.front.hosts = frozenset({f"127.0.0.1:{self.port}", f"localhost:{self.port}"})
        self._front_thread = threading.Thread(target=self.front.serve_forever, daemon=True,
                                              name="viewer-front")
        self._front_thread.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:  # drained to the end: the child never blocks on a pipe
            line = _ANSI.sub("", raw).strip()
            with self._seen:
                self.lines.append(line)
                if (m := _GRPC.search(line)) and not self.grpc_port:
                    self.grpc_port = int(m.group(1))
                if (m := _WEB.search(line)) and not self.web_port:
                    self.web_port = int(m.group(1))
                self._seen.notify_all()
        with self._seen:
            self._seen.notify_all()

    def _wait_listening(self) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        with self._seen:
            while not (self.grpc_port and self.web_port):
                left = deadline - time.monotonic()
                if self.proc.poll() is not None or left <= 0:
                    break
                self._seen.wait(timeout=min(left, 0.2))
            if self.grpc_port and self.web_port:
                return
            said = next((ln for ln in reversed(self.lines)
                         if "error" in ln.lower() or "warn" in ln.lower()), "")
        why = said.split("Error: ", 1)[-1] if said else (
            "it did not start listening in time" if self.proc.poll() is None
            else f"it exited with status {self.proc.returncode}")
        raise ViewerError(f"the Rerun viewer did not start: {why[:200]}")

    @property
    def grpc_url(self) -> str:
        """Where the SDK sends the recording (``RecordingStream.connect_grpc``)."""
        return f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"

    @property
    def url(self) -> str:
        """The one address to open: the web viewer, told where the recording is."""
        query = urllib.parse.quote(self.grpc_url, safe="")
        return f"http://127.0.0.1:{self.port}/?url={query}"

    @property
    def served(self) -> list[str]:
        """The paths the front has served (the page, its script, its WebAssembly)."""
        return list(self.front.served)

    def alive(self) -> bool:
        """Whether the child still runs."""
        return self.proc.poll() is None

    def close(self, timeout: float = 10.0) -> None:
        """End the front and the child (SIGTERM, then SIGKILL after ``timeout``)."""
        if self._front_thread is not None:
            self.front.shutdown()
            self._front_thread = None
        self.front.server_close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=timeout)
        self._reader.join(timeout=timeout)

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve_until_stopped(server: ViewerServer) -> str:
    """Block until a stop signal (Ctrl-C, SIGTERM, SIGHUP: ``stopping``) or the end of the
    child; the one line that says which."""
    from .. import stopping

    with stopping.installed():
        try:
            while server.alive():
                time.sleep(0.2)
            return f"the Rerun viewer exited (status {server.proc.returncode})"
        except KeyboardInterrupt:
            return "stopped"
