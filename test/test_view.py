"""``crawler-ros view`` and ``demo --view``: a run in Rerun's web viewer, checked with Rerun's
own tools (``rerun rrd print``, the SDK's chunk reader) against the bag read by rosbags, and
in a real browser (Debian's Chromium, driven by playwright; never a downloaded one).

What proves that the viewer loaded the recording: the web viewer's own JavaScript handle
(``window._handle``, set by Rerun's page once the app runs) exports the recording it holds
(``save_recording()``: the active recording, encoded as RRD). The test reads those bytes with
Rerun's reader: one row per ``state/legs`` message on every ``legs/leg_j``, stamps and values
equal to the bag's. That is what the viewer draws from, not a page that merely rendered.
"""

from __future__ import annotations

import base64
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rerun")

import pyarrow as pa  # noqa: E402
from readers import TYPESTORE  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

from crawler_ros.view.server import analytics_env, rerun_executable  # noqa: E402

CRAWLER_ROS = str(Path(sys.executable).with_name("crawler-ros"))
GOLDEN = Path(__file__).parent / "data" / "golden"
DOCS = Path(__file__).parents[1] / "docs"
CHROMIUM = Path("/usr/bin/chromium")
#: Flags of every browser the tests start: headless, no network of its own, a fresh profile.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync"]
#: How long the viewer may take to load a recording in a software-rendered Chromium on a
#: shared 2-core machine (measured: 5 to 35 s).
LOAD_TIMEOUT_S = 150.0


# -- the bag, read independently -----------------------------------------------------------

def bag_legs(path: Path, topic: str = "/state/legs") -> list[tuple[int, list[float]]]:
    """(header stamp ns, positions) of every ``state/legs`` message, read by rosbags."""
    out = []
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            out.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                        [float(x) for x in msg.position]))
    return out


# -- the recording, read with Rerun's own tools --------------------------------------------

def rrd_rows(path: Path) -> dict[str, int]:
    """Rows per data column (``/entity@Archetype:field``), from ``rerun rrd print -v``."""
    res = subprocess.run([str(rerun_executable()), "rrd", "print", "-v", str(path)],
                         capture_output=True, text=True, timeout=60, env=analytics_env())
    assert res.returncode == 0, res.stderr[-2000:]
    rows: dict[str, int] = {}
    for m in re.finditer(r"^Chunk\(\S+\) with (\d+) rows .* - data columns: \[(.*)\]$",
                         res.stdout, re.M):
        for column in m.group(2).split():
            rows[column] = rows.get(column, 0) + int(m.group(1))
    return rows


def rrd_series(path: Path, entity: str) -> list[tuple[int, float]]:
    """(sim_time ns, value) of the scalar series ``entity``, by the SDK's chunk reader."""
    from rerun.chunk import RrdReader

    out = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        times = rb.column("sim_time").cast(pa.int64()).to_pylist()
        values = rb.column("Scalars:scalars").to_pylist()
        out += [(t, v[0]) for t, v in zip(times, values)]
    return sorted(out)


def leg_rows(path: Path, legs: int) -> list[int]:
    """Rows of each ``legs/leg_j`` series (temporal only: the style is static)."""
    rows = rrd_rows(path)
    return [rows.get(f"/legs/leg_{j + 1}@Scalars:scalars", 0) for j in range(legs)]


def assert_legs_equal(path: Path, expected: list[tuple[int, list[float]]]) -> None:
    """Every leg's series in the recording == the bag's: one row per message, same values."""
    legs = len(expected[0][1])
    assert leg_rows(path, legs) == [len(expected)] * legs
    for j in range(legs):
        want = sorted((stamp, pos[j]) for stamp, pos in expected)
        assert rrd_series(path, f"/legs/leg_{j + 1}") == want, f"leg {j + 1}"


# -- --save ----------------------------------------------------------------------------------

def view(*args: str | Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``crawler-ros view ARGS``, to its end."""
    return subprocess.run([CRAWLER_ROS, "view", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def test_save_writes_every_leg_state_with_the_bags_values(tmp_path: Path) -> None:
    out = tmp_path / "golden.rrd"
    res = view(GOLDEN, "--save", out)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith(f"wrote {out} (40 states of the crawler /, 11 events)")
    expected = bag_legs(GOLDEN)
    assert len(expected) == 40
    assert_legs_equal(out, expected)
    rows = rrd_rows(out)
    # the rest of what the viewer shows: eps and T per segment, slip events, K for N = 2
    for i in (1, 2):
        assert rows[f"/segments/eps/segment_{i}@Scalars:scalars"] == 40
        assert rows[f"/segments/tension/segment_{i}@Scalars:scalars"] == 40
    assert rows["/stasis/tension@Points2D:positions"] == 40  # T moving in K
    assert rows["/stasis/K@LineStrips2D:strips"] == 1
    assert rows["/events@TextLog:text"] == 11
    assert all(rows[f"/regime/leg_{j}@StateChange:state"] >= 1 for j in (1, 2, 3))
    from rerun.chunk import RrdReader

    reader = RrdReader(out)
    assert [r.recording_id for r in reader.recordings()] == ["golden"]
    assert len(reader.blueprints()) == 1  # the layout travels with the file
    assert not list(tmp_path.glob(".golden.rrd.*"))  # no temporary left behind


def test_save_never_overwrites_and_never_follows_a_symlink(tmp_path: Path) -> None:
    out = tmp_path / "run.rrd"
    out.write_bytes(b"mine")
    res = view(GOLDEN, "--save", out)
    assert res.returncode == 2 and "nothing is ever overwritten" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and out.read_bytes() == b"mine"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.write_bytes(b"not yours")
    link = tmp_path / "link.rrd"
    link.symlink_to(elsewhere)
    res = view(GOLDEN, "--save", link)
    assert res.returncode == 2 and elsewhere.read_bytes() == b"not yours"
    res = view(GOLDEN, "--save", link, "--force")  # replaces the link, not its target
    assert res.returncode == 0, res.stderr
    assert not link.is_symlink() and elsewhere.read_bytes() == b"not yours"
    assert leg_rows(link, 3) == [40, 40, 40]
    (tmp_path / "dir.rrd").mkdir()
    res = view(GOLDEN, "--save", tmp_path / "dir.rrd", "--force")
    assert res.returncode == 2 and "is a directory" in res.stderr
    res = view(GOLDEN, "--save", tmp_path / "x.png")
    assert res.returncode == 2 and ".rrd" in res.stderr


@pytest.mark.parametrize("bad", ["missing", "not_a_bag"])
def test_bad_input_is_one_line(tmp_path: Path, bad: str) -> None:
    path = tmp_path / "nothing"
    if bad == "not_a_bag":
        path.write_text("hello")
    res = view(path, "--port", "0")
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr


# -- serving -----------------------------------------------------------------------------------

class Served:
    """A running ``crawler-ros view`` (or ``demo --view``): its address, its output."""

    def __init__(self, args: list[str], env: dict[str, str] | None = None) -> None:
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=env)
        self.out: list[str] = []
        self.err: list[str] = []
        self._cv = threading.Condition()
        self._drains = [threading.Thread(target=self._drain, args=(stream, lines), daemon=True)
                        for stream, lines in ((self.proc.stdout, self.out),
                                              (self.proc.stderr, self.err))]
        for t in self._drains:
            t.start()

    def _drain(self, stream: Any, lines: list[str]) -> None:
        for line in stream:
            with self._cv:
                lines.append(line.rstrip("\n"))
                self._cv.notify_all()
        with self._cv:
            lines.append("")  # end of stream
            self._cv.notify_all()

    def line(self, prefix: str, timeout: float) -> str:
        """The first stdout line starting with ``prefix`` (waits, bounded)."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while True:
                found = next((ln for ln in self.out if ln.startswith(prefix)), None)
                if found is not None or (self.out and self.out[-1] == "" and
                                         self.proc.poll() is not None):
                    break
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cv.wait(min(left, 0.5))
        assert found is not None, "\n".join(self.out + self.err)[-3000:]
        return found

    def url(self, timeout: float = 60) -> str:
        """The address printed (``viewer: URL ...``)."""
        return self.line("viewer: ", timeout).split()[1]

    def stop(self, sig: int, timeout: float = 30) -> int:
        """Send ``sig``; its exit status (killed if it does not end in time)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            status = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)
            raise
        for t in self._drains:  # its last lines read (the process may end before they are)
            t.join(timeout)
        return status

    def close(self) -> None:
        """Make sure it has ended."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)


@pytest.fixture
def served() -> Iterator[list[Served]]:
    started: list[Served] = []
    yield started
    for s in started:
        s.close()


def test_serve_on_loopback_with_a_policy_and_stop_on_sigterm(served: list[Served]) -> None:
    s = Served([CRAWLER_ROS, "view", str(GOLDEN), "--port", "0"])
    served.append(s)
    url = s.url()
    m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1"
                     r"%3A(\d+)%2Fproxy", url)
    assert m, url
    with urllib.request.urlopen(url, timeout=30) as r:
        page = r.read().decode()
        policy = r.headers["Content-Security-Policy"]
    assert "Rerun" in page and "re_viewer.js" in page
    # the page may load its own files and talk to its gRPC proxy, nothing else
    assert f"connect-src 'self' http://127.0.0.1:{m.group(2)};" in policy
    assert "default-src 'none'" in policy
    # a page of another site that rebinds its name to 127.0.0.1 is turned away
    req = urllib.request.Request(url, headers={"Host": "evil.example"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=30)
    assert e.value.code == 403
    # the port is taken while it runs: a second viewer on it says so in one line
    res = view(GOLDEN, "--port", m.group(1))
    assert res.returncode == 2 and f"127.0.0.1:{m.group(1)}" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert s.stop(signal.SIGTERM) == 0
    assert s.err[-2:] == ["crawler-ros view: stopped", ""], s.err
    assert not any("Traceback" in ln for ln in s.err)


# -- in a real browser -----------------------------------------------------------------------

@pytest.fixture
def browser(tmp_path: Path) -> Iterator[Any]:
    """Headless Debian Chromium (skipped with one line if absent), a fresh profile; every
    request it makes is recorded, and any to another host than 127.0.0.1 is refused."""
    if not CHROMIUM.exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            tempfile.mkdtemp(dir=tmp_path, prefix="chromium-"), executable_path=str(CHROMIUM),
            headless=True, args=CHROMIUM_FLAGS, viewport={"width": 1600, "height": 1000})
        ctx.requested = []  # type: ignore[attr-defined]

        def route(r: Any) -> None:
            ctx.requested.append(r.request.url)  # type: ignore[attr-defined]
            if r.request.url.startswith("http://127.0.0.1:"):
                r.continue_()
            else:
                r.abort()

        ctx.route("**/*", route)
        ctx.add_init_script(  # what the page's policy refused, for the failure messages
            "window.__refused = []; document.addEventListener('securitypolicyviolation',"
            " e => window.__refused.push(e.blockedURI));")
        try:
            yield ctx
        finally:
            ctx.close()


def viewer_recording(page: Any, path: Path) -> bool:
    """Write the recording the web viewer holds (its ``save_recording()``) to ``path``;
    False while the viewer has none yet."""
    b64 = page.evaluate("""() => {
        if (!window._handle) return null;
        let bytes;
        try { bytes = window._handle.save_recording(); } catch (e) { return null; }
        let s = '';
        for (let i = 0; i < bytes.length; i += 0x8000)
            s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
        return btoa(s);
    }""")
    if b64 is None:
        return False
    path.write_bytes(base64.b64decode(b64))
    return True


def wait_for_legs(page: Any, path: Path, rows: int, legs: int, timeout: float) -> list[int]:
    """Poll the viewer's recording until every leg has ``rows`` rows (bounded); the last
    counts seen."""
    seen: list[int] = []
    deadline = time.monotonic() + timeout
    for _ in range(int(timeout)):  # bounded in count and in time
        if viewer_recording(page, path):
            seen = leg_rows(path, legs)
            if seen == [rows] * legs:
                break
        if time.monotonic() > deadline:
            break
        page.wait_for_timeout(1000)  # each look copies the whole recording out of the page
    return seen


def slip_pixels(png: Path) -> dict[str, int]:
    """Pixels in the slip colours' hues (blue: sliding forward, red: backward) of a
    screenshot; the regime timeline's bars make thousands, an empty viewer next to none."""
    import numpy as np
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return {"+": int(((b > r + 80) & (b > g + 40)).sum()),
            "-": int(((r > g + 100) & (r > b + 100)).sum())}


def shot_with_slips(page: Any, shot: Path, timeout: float = 30.0) -> dict[str, int]:
    """Screenshots of the page until its regime timeline shows both slip colours (the viewer
    draws the frames the data needs after it holds the data); bounded in count and time. The
    last count."""
    colours: dict[str, int] = {}
    deadline = time.monotonic() + timeout
    for _ in range(int(timeout * 4)):
        page.screenshot(path=str(shot))
        colours = slip_pixels(shot)
        if (colours["+"] > 3000 and colours["-"] > 3000) or time.monotonic() > deadline:
            break
        page.wait_for_timeout(250)
    return colours


def look(ctx: Any, url: str) -> Any:
    """Open ``url`` in a new tab."""
    page = ctx.new_page()
    page.goto(url, timeout=60_000)
    return page


def only_local(ctx: Any) -> list[str]:
    """The requests that went elsewhere than 127.0.0.1 (there must be none)."""
    return [u for u in ctx.requested if not u.startswith("http://127.0.0.1:")]


@pytest.mark.slow
def test_chromium_loads_the_recorded_run(browser: Any, served: list[Served],
                                         tmp_path: Path) -> None:
    s = Served([CRAWLER_ROS, "view", str(GOLDEN), "--port", "0"])
    served.append(s)
    url = s.url()
    t0 = time.monotonic()
    page = look(browser, url)
    held = tmp_path / "in_the_browser.rrd"
    seen = wait_for_legs(page, held, 40, 3, LOAD_TIMEOUT_S)
    loaded_s = time.monotonic() - t0
    assert seen == [40, 40, 40], f"the viewer holds {seen} leg rows after {loaded_s:.0f} s"
    assert_legs_equal(held, bag_legs(GOLDEN))
    from rerun.chunk import RrdReader

    assert [r.recording_id for r in RrdReader(held).recordings()] == ["golden"]
    colours = shot_with_slips(page, tmp_path / "golden.png")
    assert colours["+"] > 3000 and colours["-"] > 3000, colours
    assert only_local(browser) == [], page.evaluate("() => window.__refused")
    assert s.stop(signal.SIGINT) == 0
    assert s.err[-2:] == ["crawler-ros view: stopped", ""], s.err
    print(f"viewer loaded the golden bag in {loaded_s:.1f} s; refused by the page's policy: "
          f"{sorted(set(page.evaluate('() => window.__refused')))}")


@pytest.mark.slow
def test_demo_view_streams_the_live_run_to_chromium(browser: Any, served: list[Served],
                                                    domain: int, tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    from ros_helpers import ros_env

    out = tmp_path / "live"
    s = Served([CRAWLER_ROS, "demo", "--view", "--view-port", "0", "--periods", "1", "--gait",
                "backward", "--output", str(out)], env=ros_env(domain, tmp_path))
    served.append(s)
    url = s.url()
    page = look(browser, url)
    held = tmp_path / "live.rrd"
    # while the run goes on (real time), the viewer already holds some of it
    first: list[int] = []
    for _ in range(int(LOAD_TIMEOUT_S)):  # bounded
        if viewer_recording(page, held) and (first := leg_rows(held, 3))[0] > 0:
            break
        if s.proc.poll() is not None:
            break
        page.wait_for_timeout(500)
    still = s.line("viewer: still serving", timeout=120)
    assert url in still
    assert first and first[0] > 0, "the viewer showed nothing of the live run"
    expected = bag_legs(out)
    assert expected and f"recorded {out} ({len(expected)} states)" in "\n".join(s.out)
    seen = wait_for_legs(page, held, len(expected), 3, LOAD_TIMEOUT_S)
    assert seen == [len(expected)] * 3
    assert_legs_equal(held, expected)  # every state the recorder wrote, with its values
    shot = tmp_path / "demo.png"
    colours = shot_with_slips(page, shot)
    assert colours["+"] > 3000 and colours["-"] > 3000, colours
    if os.environ.get("CRAWLER_DOCS_SCREENSHOTS") == "1":
        (DOCS / "view.png").write_bytes(shot.read_bytes())
    assert only_local(browser) == [], page.evaluate("() => window.__refused")
    assert s.stop(signal.SIGINT) == 0
    assert "crawler-ros demo: viewer stopped" in s.err
