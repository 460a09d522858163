"""A sweep's processes and connections: capped workers that die with the sweep, SIGTERM and
SIGHUP handled as Ctrl-C, a bounded connection to a Dask scheduler (real loopback servers
that accept and stay silent, or answer HTTP; a real TLS cluster), the progress line, and
the documented cluster commands bound to loopback.

Every wait is on a condition, bounded; no figure is asserted inside a wall-time window.
"""

from __future__ import annotations

import http.server
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pq = pytest.importorskip("pyarrow.parquet")
psutil = pytest.importorskip("psutil")

from ros_helpers import wait_until  # noqa: E402

from crawler_ros.cli.main import main as cli_main  # noqa: E402
from crawler_ros.cli.progress import Progress  # noqa: E402
from crawler_ros.sweep.execute import max_workers  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BASE = """crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0,
          friction_backward: 1.5}
gait: {name: backward, amplitude: 6.0, phase_duration: 1.0}
"""
SMALL = BASE + """periods: 10
chunk_points: 4
vary:
  amplitude: {from: 1, to: 8, count: 16}
"""
#: Seconds of CPU in small chunks: long enough that it is still running when a test stops it
#: (an N = 8 lean gait plays ~300 intervals a point).
LONG = """crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0,
          friction_backward: 2.0}
gait: {name: lean, amplitude: 6.0, phase_duration: 1.0}
periods: 200
chunk_points: 100
vary:
  segments: [8]
  friction_backward: {from: 1.5, to: 3.0, count: 200}
  amplitude: {from: 4.0, to: 8.0, count: 100}
"""


def command(spec: Path, out: Path, *args: str, checkpoint: str = "0") -> list[str]:
    """The sweep command; by default each chunk is stored when done (``--checkpoint 0``),
    so that a test sees the chunk files appear while the sweep runs."""
    return [sys.executable, "-m", "crawler_ros.cli.main", "sweep", str(spec), "--out",
            str(out), "--no-atlas", "--checkpoint", checkpoint, *args]


def write(tmp_path: Path, text: str, name: str = "spec") -> Path:
    spec = tmp_path / f"{name}.yaml"
    spec.write_text(text)
    return spec


# -- workers ---------------------------------------------------------------------------------


def test_workers_capped_with_the_reason(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    cap, _why = max_workers()
    spec = write(tmp_path, SMALL)
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers",
                     "10000"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == err.splitlines()[0] and f"--workers: at most {cap} here (" in err
    assert "cores" in err or "memory" in err
    assert not (tmp_path / "o").exists()  # refused before anything, nothing forked


def _pool_workers(proc: subprocess.Popen, count: int) -> list:
    """The sweep's worker processes, once ``count`` are up and a chunk is stored."""
    parent = psutil.Process(proc.pid)
    found: list = []

    def up() -> bool:
        found[:] = parent.children()
        return len(found) >= count

    assert wait_until(up, 120, 0.02), "the pool's workers did not start"
    return found


def _start_long(tmp_path: Path) -> tuple[subprocess.Popen, list, list[str], Path]:
    workers = max_workers()[0]
    if workers < 2:
        pytest.skip("one core: the sweep runs in its own process, without a pool")
    out = tmp_path / "out"
    cmd = command(write(tmp_path, LONG), out, "--workers", "2")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        children = _pool_workers(proc, 2)
        assert wait_until(lambda: any((out / "chunks").glob("part-*.parquet"))
                          or proc.poll() is not None, 120, 0.01)
        assert proc.poll() is None, "the sweep ended before it could be stopped"
    except BaseException:
        proc.kill()
        proc.wait(30)
        raise
    return proc, children, cmd, out


def _running(p: psutil.Process) -> bool:
    """Alive and not a zombie (an orphan's new parent may be slow to reap it)."""
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _gone(children: list) -> list:
    """The processes among ``children`` still running after a bounded wait."""
    wait_until(lambda: not any(_running(p) for p in children), 30, 0.05)
    alive = [p for p in children if _running(p)]
    for p in alive:  # never leave them behind, whatever the assertion says
        p.kill()
    return alive


def test_workers_die_with_a_killed_sweep(tmp_path: Path) -> None:
    """SIGKILL leaves the sweep no chance to stop its workers: they end on their own
    (the kernel's death signal, or their watchdog)."""
    proc, children, _cmd, _out = _start_long(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)
    assert _gone(children) == []


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_stop_signals_say_how_to_resume(sig: int, tmp_path: Path) -> None:
    proc, children, cmd, out = _start_long(tmp_path)
    proc.send_signal(sig)
    _stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    name = "Ctrl-C" if sig == signal.SIGINT else signal.Signals(sig).name
    assert err.strip().splitlines() == [err.strip()], err
    assert re.fullmatch(rf"crawler-ros: sweep interrupted \({name}\) while computing: "
                        r"[\d,]+ of 20,000 points are stored in .*out; run the same command "
                        r"again to resume\n", err), err
    assert _gone(children) == []
    stored = sorted((out / "chunks").glob("part-*.parquet"))
    assert stored and not list((out / "chunks").glob(".part-*"))
    if sig == signal.SIGTERM:  # resumable: the stored chunks pass the checks and are kept
        from crawler_ros.sweep import SweepDir, load_sweep

        sweep, text = load_sweep(cmd[4])
        d = SweepDir(out, sweep, text)
        try:
            assert len(d.done_chunks()) == len(stored)
        finally:
            d.close()


def test_a_stop_signal_stores_the_chunks_held_in_memory(tmp_path: Path) -> None:
    """Within the checkpoint, finished chunks stay in memory (no file); SIGTERM stores
    them before the sweep ends, and the same command resumes from them."""
    spec = write(tmp_path, LONG.replace("count: 200}", "count: 1000}"))  # 100,000 points
    out = tmp_path / "out"
    cmd = command(spec, out, "--workers", "1", checkpoint="3600")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        me = psutil.Process(proc.pid)

        def cpu() -> float:
            times = me.cpu_times()
            return times.user + times.system

        # its own CPU, not wall time: past the imports (about 1 s), hundreds of chunks done
        assert wait_until(lambda: proc.poll() is not None or cpu() > 3.0, 120, 0.05)
        assert proc.poll() is None, "the sweep ended before it could be stopped"
        assert not list((out / "chunks").glob("*")), "a chunk stored within the checkpoint"
        proc.send_signal(signal.SIGTERM)
        _o, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait(30)
    assert proc.returncode == 143, err
    stored = sorted((out / "chunks").glob("part-*.parquet"))
    said = re.search(r"([\d,]+) of 100,000 points are stored", err)
    assert stored and said, err
    assert int(said.group(1).replace(",", "")) == 100 * len(stored)  # 100 points a chunk
    from crawler_ros.sweep import SweepDir, load_sweep

    sweep, text = load_sweep(spec)
    d = SweepDir(out, sweep, text)
    try:
        assert len(d.done_chunks()) == len(stored)  # each passes the checks: resumable
    finally:
        d.close()


def test_a_signal_at_the_small_end_resumes_to_every_point(tmp_path: Path) -> None:
    """SIGTERM, then the same command: every point once, in order."""
    spec = write(tmp_path, LONG.replace("count: 200}", "count: 30}"))
    out = tmp_path / "out"
    proc = subprocess.Popen(command(spec, out, "--workers", "1"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert wait_until(lambda: any((out / "chunks").glob("part-*.parquet"))
                          or proc.poll() is not None, 120, 0.01)
        proc.send_signal(signal.SIGTERM)
        _o, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait(30)
    if proc.returncode == 0:
        pytest.skip("the sweep ended before the signal came")  # nothing left to resume
    assert proc.returncode == 143, err
    again = subprocess.run(command(spec, out), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "resuming" in again.stderr, again.stderr
    assert pq.read_table(out / "results.parquet").column("point").to_pylist() == list(
        range(3000))


WATCHED = """
import os, sys, time, multiprocessing
from crawler_ros import processes
if sys.argv[1] == "watchdog":
    processes.die_with_parent = lambda sig=None: False  # the portable fallback alone
else:
    processes._watch = lambda parent: None  # the kernel's death signal alone
def child(parent):
    processes.exit_with_parent(parent)
    time.sleep(600)
p = multiprocessing.get_context("fork").Process(target=child, args=(os.getpid(),))
p.start()
print(p.pid, flush=True)
time.sleep(600)
"""


@pytest.mark.parametrize("mode", ["watchdog", "death signal"])
def test_each_way_of_ending_with_the_parent_works_alone(mode: str) -> None:
    if mode == "death signal" and not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    proc = subprocess.Popen([sys.executable, "-c", WATCHED, mode], stdout=subprocess.PIPE,
                            text=True)
    try:
        child = psutil.Process(int(proc.stdout.readline()))
        assert wait_until(lambda: child.status() == psutil.STATUS_SLEEPING, 30)
    finally:
        proc.kill()
        proc.wait(30)
    assert _gone([child]) == []


# -- Dask: a bounded connection --------------------------------------------------------------


HELD: dict[int, list[socket.socket]] = {}  # silent_port's accepted connections, by port


@pytest.fixture
def silent_port() -> Iterator[int]:
    """A loopback TCP server that accepts every connection and never sends a byte."""
    server = socket.create_server(("127.0.0.1", 0))
    held: list[socket.socket] = []
    HELD[server.getsockname()[1]] = held
    stop = threading.Event()

    def serve() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except (TimeoutError, OSError):
                continue

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join(5)
    for c in held:
        c.close()
    server.close()


@pytest.fixture
def http_port() -> Iterator[int]:
    """A real HTTP server on loopback (it waits for a request line that never comes)."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                             http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


@pytest.fixture
def answering_port() -> Iterator[int]:
    """A server that answers every connection at once with an HTTP error and closes (as a
    web proxy does): Dask reads the text as frame lengths."""
    server = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()

    def serve() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                c = server.accept()[0]
            except (TimeoutError, OSError):
                continue
            c.sendall(b"HTTP/1.0 426 Upgrade Required\r\nconnection: close\r\n\r\n")
            c.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join(5)
    server.close()


def _scheduler_run(tmp_path: Path, address: str, *args: str,
                   env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    pytest.importorskip("distributed")
    return subprocess.run(command(write(tmp_path, SMALL), tmp_path / "out", "--scheduler",
                                  address, *args), capture_output=True, text=True,
                          timeout=120, env=env)


@pytest.mark.parametrize("server,reason", [
    ("silent_port", "no Dask scheduler answered at tcp://127.0.0.1:{port} within 2 s "
                    "(--connect-timeout)"),
    ("http_port", "no Dask scheduler answered at tcp://127.0.0.1:{port} within 2 s"),
    ("answering_port", "tcp://127.0.0.1:{port} is not a Dask scheduler (the handshake "
                       "failed"),
])
def test_a_port_that_does_not_speak_dask_ends_in_one_line(
        server: str, reason: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    port = request.getfixturevalue(server)
    r = _scheduler_run(tmp_path, f"tcp://127.0.0.1:{port}", "--connect-timeout", "2")
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [r.stderr.strip()], r.stderr
    assert reason.format(port=port) in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()  # refused before DIR is touched


def test_sigterm_while_connecting_is_one_line(silent_port: int, tmp_path: Path) -> None:
    """Stopped before any point is computed (here, waiting on a silent scheduler): main's
    one line, 143, nothing written."""
    pytest.importorskip("distributed")
    proc = subprocess.Popen(command(write(tmp_path, SMALL), tmp_path / "out", "--scheduler",
                                    f"tcp://127.0.0.1:{silent_port}", "--connect-timeout",
                                    "120"), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert wait_until(lambda: HELD[silent_port] or proc.poll() is not None, 120, 0.01)
        proc.send_signal(signal.SIGTERM)
        _o, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait(30)
    assert proc.returncode == 143 and err == "crawler-ros: interrupted (SIGTERM)\n", err
    assert not (tmp_path / "out").exists()


def test_nothing_listening_is_said_at_once(tmp_path: Path) -> None:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))  # bound, not listening: connections are refused
    try:
        r = _scheduler_run(tmp_path, f"127.0.0.1:{s.getsockname()[1]}")
    finally:
        s.close()
    assert r.returncode == 2 and "(connection refused)" in r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]


@pytest.mark.parametrize("args,reason", [
    (["--scheduler", "ws://127.0.0.1:1"], "the schemes taken are tcp://, tls://"),
    (["--scheduler", "tls://127.0.0.1:1"], "tls:// needs Dask's TLS settings"),
    (["--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "0"], "must be > 0"),
    (["--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "nan"], "must be > 0"),
])
def test_scheduler_options_refused_in_one_line(args: list[str], reason: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed")
    for k in list(os.environ):
        if k.startswith("DASK_DISTRIBUTED__COMM__TLS"):
            monkeypatch.delenv(k)
    spec = write(tmp_path, SMALL)
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and reason in err, err


def _certificates(d: Path) -> dict[str, str]:
    """A CA and a certificate for 127.0.0.1 signed by it (openssl)."""
    def ssl(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True, timeout=60)

    ssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out",
        "ca.pem", "-days", "2", "-subj", "/CN=crawler-test-ca")
    ssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "key.pem", "-out", "req.csr",
        "-subj", "/CN=127.0.0.1")
    (d / "ext.cnf").write_text("subjectAltName=IP:127.0.0.1\n")
    ssl("x509", "-req", "-in", "req.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
        "-CAcreateserial", "-out", "cert.pem", "-days", "2", "-extfile", "ext.cnf")
    return {"ca": str(d / "ca.pem"), "cert": str(d / "cert.pem"), "key": str(d / "key.pem")}


def test_tls_cluster_gives_the_local_results(tmp_path: Path) -> None:
    """A real TLS LocalCluster; this sweep's certificates come from Dask's configuration
    (environment variables), as docs/atlas.md says."""
    distributed = pytest.importorskip("distributed")
    from distributed.security import Security

    if subprocess.run(["which", "openssl"], capture_output=True).returncode:
        pytest.skip("no openssl to make certificates")
    c = _certificates(tmp_path)
    security = Security(tls_ca_file=c["ca"], tls_client_cert=c["cert"], tls_client_key=c["key"],
                        tls_scheduler_cert=c["cert"], tls_scheduler_key=c["key"],
                        tls_worker_cert=c["cert"], tls_worker_key=c["key"],
                        require_encryption=True)
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": c["ca"],
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": c["cert"],
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": c["key"]}
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", protocol="tls", security=security,
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tls://127.0.0.1:")
        r = _scheduler_run(tmp_path, cluster.scheduler_address, env=env)
    assert r.returncode == 0, r.stderr
    spec = write(tmp_path, SMALL, "local")
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "local"), "--no-atlas",
                     "--workers", "1"]) == 0
    assert ((tmp_path / "out" / "results.parquet").read_bytes()
            == (tmp_path / "local" / "results.parquet").read_bytes())


# -- progress --------------------------------------------------------------------------------


class _Stream:
    def __init__(self, tty: bool) -> None:
        self.text = ""
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty

    def write(self, s: str) -> None:
        self.text += s

    def flush(self) -> None:
        pass


def test_progress_line_says_done_rate_and_eta() -> None:
    p = Progress(1_000_000, "sweep", stream=_Stream(True), unit="points", start=200_000)
    line = p.line(400_000, now=p._start + 20.0)  # 200k in 20 s: 10k/s, 600k to go: 60 s
    assert "40.0%" in line and "400k/1M points" in line and "10k/s" in line
    assert "ETA  1m00s" in line
    assert "ETA     --" in p.line(200_000, now=p._start + 1.0)  # nothing run yet: no rate


@pytest.mark.parametrize("tty,enabled,shown", [(True, None, True), (False, None, False),
                                               (False, True, True), (True, False, False)])
def test_progress_shows_on_a_terminal_or_when_asked(tty: bool, enabled: bool | None,
                                                    shown: bool) -> None:
    stream = _Stream(tty)
    p = Progress(100, "sweep", stream=stream, min_total=1, unit="points", enabled=enabled)
    p.update(10)
    p.close()
    assert bool(stream.text) == shown
    if shown and tty:  # redrawn in place, erased at the end
        assert stream.text.startswith("\rsweep [") and stream.text.endswith("\r")
    if shown and not tty:  # a log: whole lines, the last one at the end
        assert stream.text.endswith("\n") and "\r" not in stream.text
        assert "100 points" in stream.text.splitlines()[-1]


def test_sweep_progress_on_a_terminal(tmp_path: Path) -> None:
    """stderr a real pseudo-terminal: the line with points, rate and ETA is drawn."""
    import pty

    master, slave = pty.openpty()
    spec = write(tmp_path, SMALL)
    proc = subprocess.Popen(command(spec, tmp_path / "out", "--workers", "1"),
                            stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    seen = b""
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the other end closed: the sweep ended
                break
            if not chunk:
                break
            seen += chunk
    finally:
        os.close(master)
        proc.wait(60)
    assert proc.returncode == 0, seen
    assert b"\rsweep [" in seen and b"/16 points" in seen and b"ETA" in seen


@pytest.mark.parametrize("flag,shown", [("--progress", True), ("--no-progress", False),
                                        (None, False)])
def test_sweep_progress_option_without_a_terminal(flag: str | None, shown: bool,
                                                  tmp_path: Path) -> None:
    spec = write(tmp_path, SMALL)
    r = subprocess.run(command(spec, tmp_path / "out", "--workers", "1",
                               *([flag] if flag else [])), capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert ("sweep [" in r.stderr) == shown, r.stderr
    if shown:
        assert re.search(r"100\.0%  16/16 points .*ETA", r.stderr.splitlines()[-1])


def test_simulate_progress_option(tmp_path: Path) -> None:
    schedule = tmp_path / "s.yaml"
    schedule.write_text("crawler: {stiffness: [1.0, 1.0], rest_length: [1.0, 1.0], "
                        "friction_forward: 1.0, friction_backward: 1.5}\n"
                        "schedule:\n  - repeat: 30000\n    steps:\n"
                        "      - {duration: 1.0, eps_rate: [1.0, 0.0]}\n"
                        "      - {duration: 1.0, eps_rate: [-1.0, 0.0]}\n")
    r = subprocess.run([sys.executable, "-m", "crawler_ros.cli.main", "simulate",
                        str(schedule), "--progress"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert re.search(r"simulate \[#+\] 100\.0%  60k/60k intervals", r.stderr), r.stderr


# -- docs ------------------------------------------------------------------------------------


def _cluster_commands() -> list[str]:
    text = (ROOT / "docs" / "atlas.md").read_text()
    block = re.search(r"<!-- loopback-cluster -->\n```\n(.*?)```", text, re.S)
    assert block, "docs/atlas.md: the loopback cluster commands are missing"
    return [line.split("#")[0].strip() for line in block.group(1).splitlines()
            if line.strip() and not line.startswith("#")]


def _free_port() -> int:
    with socket.create_server(("127.0.0.1", 0)) as s:
        return s.getsockname()[1]


def test_documented_cluster_listens_on_loopback_only(tmp_path: Path) -> None:
    """docs/atlas.md's `dask scheduler`, `dask worker` and `crawler-ros sweep` commands, as
    written (ports moved to free ones): every socket they listen on is 127.0.0.1, and the
    sweep runs on them."""
    pytest.importorskip("distributed")
    bin_dir = Path(sys.executable).parent
    ports = {"8786": str(_free_port()), "8787": str(_free_port())}
    commands = _cluster_commands()
    assert [c.split()[:2] for c in commands] == [["dask", "scheduler"], ["dask", "worker"],
                                                 ["crawler-ros", "sweep"]], commands
    for c in commands[:2]:
        assert "0.0.0.0" not in c
    spec = write(tmp_path, SMALL)

    def argv(line: str) -> list[str]:
        words = re.sub(r"\b(8786|8787)\b", lambda m: ports[m.group(1)], line).split()
        words = [str(spec) if w.endswith(".yaml") else w for w in words]
        words = [str(tmp_path / "out") if w.startswith("runs/") else w for w in words]
        return [str(bin_dir / words[0]), *words[1:]]

    started = []
    try:
        for line in commands[:2]:
            started.append(subprocess.Popen(argv(line), stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL, cwd=tmp_path))

        def listening() -> list:
            found = []
            for p in started:
                for q in [psutil.Process(p.pid), *psutil.Process(p.pid).children(True)]:
                    found += [c.laddr for c in q.net_connections("inet")
                              if c.status == psutil.CONN_LISTEN]
            return found

        # scheduler, its dashboard, and the worker's own two (nanny and worker, or worker
        # and dashboard) at the least
        assert wait_until(lambda: len(listening()) >= 4, 120, 0.2), listening()
        r = subprocess.run(argv(commands[2]) + ["--no-atlas"], capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stderr
        addresses = listening()
        assert addresses and all(a.ip == "127.0.0.1" for a in addresses), addresses
    finally:
        for p in reversed(started):
            p.terminate()
        for p in reversed(started):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(30)
    assert pq.read_table(tmp_path / "out" / "results.parquet").num_rows == 16
