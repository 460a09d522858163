"""A new user's first hour: ``pip install`` with no extras into a fresh venv, every command.

The package is copied (the files git would commit, nothing ignored) and installed into a new
``python -m venv`` with plain pip and no extras: numpy, pyyaml, mcap and mcap-ros2-support
come from the index (pip's own cache keeps the second run fast). Then every ``crawler-ros``
sub-command runs there: each works, or says in one line which extra to install and exits 2.
Never a traceback.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.new_user

#: What pip prints when the index cannot be reached: then the test cannot run here.
OFFLINE = ("NewConnectionError", "Temporary failure in name resolution", "Network is "
           "unreachable", "No route to host", "ProxyError", "Could not fetch URL")

#: The one line of each command that needs an extra this install does not have (the extras'
#: names are setup.py's, the wording the README's).
NEEDS_ROS = ("crawler-ros demo needs the ROS 2 wheels and matplotlib: "
             "pip install 'crawler_ros[ros,plot]'")
NEEDS_PLOT = "crawler-ros plot needs matplotlib: pip install 'crawler_ros[plot]'"
NEEDS_SWEEP = ("crawler-ros sweep needs dask, distributed and pyarrow: "
               "pip install 'crawler_ros[sweep]'")
NEEDS_VIEW = "crawler-ros view needs rerun-sdk: pip install 'crawler_ros[view]'"


def _clean_env(venv: Path, home: Path) -> dict[str, str]:
    """A shell of a user who has never heard of ROS: no ROS, ament or Python path variables."""
    keep = {k: v for k, v in os.environ.items()
            if k in ("LANG", "LC_ALL", "TMPDIR", "PIP_CACHE_DIR", "PIP_INDEX_URL",
                     "PIP_EXTRA_INDEX_URL", "HTTP_PROXY", "HTTPS_PROXY", "NO_PROXY")}
    cache = os.environ.get("PIP_CACHE_DIR") or str(Path.home() / ".cache" / "pip")
    return {**keep, "PATH": f"{venv / 'bin'}:/usr/local/bin:/usr/bin:/bin",
            "HOME": str(home), "PIP_CACHE_DIR": cache, "PIP_DISABLE_PIP_VERSION_CHECK": "1"}


def _source_copy(dest: Path) -> Path:
    """The tree as a clone would have it: tracked and new files, nothing git ignores."""
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], cwd=ROOT, capture_output=True, check=True,
                           timeout=30).stdout.decode().split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file():  # a file deleted but not yet committed is skipped
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    return dest


class FreshInstall:
    """``crawler_ros`` installed with no extras in a venv of its own."""

    def __init__(self, base: Path) -> None:
        self.base = base
        self.venv = base / "venv"
        self.env = _clean_env(self.venv, base / "home")
        (base / "home").mkdir()
        src = _source_copy(base / "src")
        subprocess.run([sys.executable, "-m", "venv", str(self.venv)], check=True,
                       timeout=120, env=self.env, capture_output=True)
        pip = subprocess.run([str(self.venv / "bin" / "python"), "-m", "pip", "install", "-q",
                              str(src)], capture_output=True, text=True, timeout=600,
                             env=self.env, cwd=base)
        if pip.returncode != 0:
            out = pip.stdout + pip.stderr
            if any(s in out for s in OFFLINE):
                pytest.skip(f"the package index cannot be reached: {out.strip()[-300:]}")
            pytest.fail(f"pip install with no extras failed:\n{out[-3000:]}")

    def python(self, code: str) -> subprocess.CompletedProcess[str]:
        """Run Python code in the fresh venv (outside the source tree)."""
        return subprocess.run([str(self.venv / "bin" / "python"), "-c", code],
                              capture_output=True, text=True, timeout=60, env=self.env,
                              cwd=self.base)

    def cli(self, *args: str | Path) -> subprocess.CompletedProcess[str]:
        """``crawler-ros ARGS`` as the user types it."""
        return subprocess.run([str(self.venv / "bin" / "crawler-ros"), *map(str, args)],
                              capture_output=True, text=True, timeout=120, env=self.env,
                              cwd=self.base)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> FreshInstall:
    return FreshInstall(tmp_path_factory.mktemp("new_user"))


def make_bag(path: Path) -> None:
    """A small recorded run of the two-segment crawler, serialised by rosbags (not by us)."""
    np = pytest.importorskip("numpy")
    typestore = pytest.importorskip("rosbags.typesys").get_typestore(
        pytest.importorskip("rosbags.typesys").Stores.ROS2_JAZZY)
    from crawler_ros.bag import BagWriter, QosProfile
    from crawler_ros.model import Crawler, CrawlerParams

    js, header, stamp = (typestore.types[t] for t in (
        "sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    string = typestore.types["std_msgs/msg/String"]
    model = {"stiffness": [1.0, 1.0], "rest_length": [1.0, 1.0], "friction_forward": [1.0],
             "friction_backward": [1.5]}
    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    w = BagWriter(path)
    for t, kind in (("/state/legs", "sensor_msgs/msg/JointState"),
                    ("/state/segments", "sensor_msgs/msg/JointState"),
                    ("/state/regime", "std_msgs/msg/String"),
                    ("/state/model", "std_msgs/msg/String")):
        w.add_topic(t, kind, [QosProfile()])
    w.write("/state/model", bytes(typestore.serialize_cdr(
        string(data=json.dumps(model)), "std_msgs/msg/String")), 0)
    rate = (0.0, -3.0)
    for k in range(60):  # 0.6 s of the first phase of the backward gait, ticks of 10 ms
        ns = k * 10_000_000
        if k:
            crawler.advance(rate, 0.01)
        h = header(stamp=stamp(sec=0, nanosec=ns), frame_id="world")
        s = crawler.state()
        for topic, pos, vel, eff in (("/state/legs", s.legs, s.velocity, s.friction),
                                     ("/state/segments", s.eps, rate if k else (0.0, 0.0),
                                      s.tension)):
            m = js(header=h, name=[""] * len(pos), position=np.asarray(pos, float),
                   velocity=np.asarray(vel, float), effort=np.asarray(eff, float))
            w.write(topic, bytes(typestore.serialize_cdr(m, "sensor_msgs/msg/JointState")), ns)
        w.write("/state/regime", bytes(typestore.serialize_cdr(
            string(data=s.regime.code), "std_msgs/msg/String")), ns)
    w.close()


def one_line(res: subprocess.CompletedProcess[str], want: str) -> None:
    """Exit 2, exactly ``want`` on stderr, nothing on stdout, no traceback."""
    assert (res.returncode, res.stderr.strip(), res.stdout) == (2, want, ""), \
        res.stdout + res.stderr


@pytest.mark.slow
def test_no_extras_install_has_the_runtime_dependencies_only(fresh: FreshInstall) -> None:
    res = fresh.python(
        "import importlib.util as u; print([m for m in ('rclpy', 'matplotlib', 'dask', "
        "'pyarrow', 'foxglove') if u.find_spec(m)]); import mcap, mcap_ros2, numpy, yaml")
    assert res.returncode == 0 and res.stdout.strip() == "[]", res.stdout + res.stderr


@pytest.mark.slow
def test_every_command_works_or_names_its_extra(fresh: FreshInstall, tmp_path: Path) -> None:
    listed = fresh.python("from crawler_ros.cli.main import build_parser; "
                          "p = build_parser(); print(' '.join(sorted(p._subparsers"
                          "._group_actions[0].choices)))")
    assert listed.returncode == 0, listed.stderr
    commands = set(listed.stdout.split())
    # every command of the installed crawler-ros has its case below (a new one must add it)
    assert commands == {"demo", "simulate", "info", "resim", "export", "repair", "plot",
                        "sweep", "build-interfaces", "view"}, commands
    for args in (["--help"], ["--version"], *([c, "--help"] for c in sorted(commands))):
        res = fresh.cli(*args)
        assert res.returncode == 0 and "Traceback" not in res.stderr, (args, res.stderr)
        assert res.stdout.strip(), args
    assert fresh.cli("--version").stdout.startswith("crawler-ros 0.1.0")

    schedule = fresh.base / "src" / "config" / "demo_schedule.yaml"
    res = fresh.cli("simulate", schedule)
    assert res.returncode == 0 and "displacement" in res.stdout, res.stdout + res.stderr
    res = fresh.cli("simulate", schedule, "--json", "--trace", tmp_path / "trace.csv")
    assert res.returncode == 0, res.stderr
    assert set(json.loads(res.stdout)) >= {"legs", "tension", "regime", "energy"}
    assert (tmp_path / "trace.csv").read_text().startswith("time,")

    bag = tmp_path / "run"
    make_bag(bag)
    res = fresh.cli("info", bag)
    assert res.returncode == 0 and "/state/legs" in res.stdout, res.stdout + res.stderr
    res = fresh.cli("resim", bag)
    assert res.returncode == 0 and "ok" in res.stdout, res.stdout + res.stderr
    res = fresh.cli("export", bag, "--csv", tmp_path / "csv")
    assert res.returncode == 0, res.stdout + res.stderr
    assert len((tmp_path / "csv" / "legs.csv").read_text().splitlines()) == 61  # + header
    res = fresh.cli("repair", bag)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stdout + res.stderr
    assert fresh.cli("info", bag).returncode == 0  # still a bag

    # the commands that need an extra say which, before they write anything
    one_line(fresh.cli("plot", bag, "-o", tmp_path / "run.png"), NEEDS_PLOT)
    assert not (tmp_path / "run.png").exists()
    one_line(fresh.cli("demo", "--output", tmp_path / "demo"), NEEDS_ROS)
    assert not list(tmp_path.glob("demo*"))
    spec = tmp_path / "sweep.yaml"
    spec.write_text("gait: backward\n")
    one_line(fresh.cli("sweep", spec, "--out", tmp_path / "sweep"), NEEDS_SWEEP)
    assert not (tmp_path / "sweep").exists()
    # build-interfaces: the ROS wheels and build tools (or first cmake and a compiler)
    res = fresh.cli("build-interfaces")
    assert res.returncode == 2 and res.stdout == "", res.stdout + res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert res.stderr.startswith("crawler-ros build-interfaces needs "), res.stderr
    assert res.stderr.rstrip().endswith(("pip install 'crawler_ros[ros,interfaces]'",
                                         "cmake", "g++", "make", "python3-dev")), res.stderr
    assert not (fresh.venv / ".crawler_ros-interfaces.json").exists()
    one_line(fresh.cli("view", bag), NEEDS_VIEW)


def test_errors_are_one_line_in_the_fresh_install(fresh: FreshInstall, tmp_path: Path) -> None:
    for args, part in ((["info", tmp_path], f"crawler-ros: error: {tmp_path}: no .mcap files"),
                       (["simulate", tmp_path / "none.yaml"],
                        f"crawler-ros: error: {tmp_path / 'none.yaml'}: No such file")):
        res = fresh.cli(*args)
        assert res.returncode == 2 and res.stderr.startswith(part), res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and ": :" not in res.stderr
    res = fresh.cli("demo", "--bogus")
    assert res.returncode == 2 and "Traceback" not in res.stderr  # argparse's usage line


def test_help_is_plain_text_with_examples(fresh: FreshInstall) -> None:
    top = fresh.cli("--help").stdout
    assert "``" not in top and "**" not in top and ":class:" not in top, top
    assert "examples:" in top
    for command in ("demo", "simulate", "info", "resim", "export", "repair", "plot", "sweep",
                    "build-interfaces", "view"):
        text = fresh.cli(command, "--help").stdout
        usage, _, rest = text.partition("\n\n")
        assert rest.strip() and not rest.startswith("positional"), (command, text)  # a description
        assert "crawler-ros " + command in text.split("options:")[-1], (command, text)  # example


def test_a_closed_pipe_ends_quietly(fresh: FreshInstall, tmp_path: Path) -> None:
    """``crawler-ros simulate ... | head``: the reader leaves early; no error, no traceback."""
    schedule = tmp_path / "long.yaml"  # ~2 MB of JSON events: far more than a pipe holds
    schedule.write_text("crawler: {stiffness: [1.0, 1.0], rest_length: [1.0, 1.0], "
                        "friction_forward: 1.0, friction_backward: 1.5}\n"
                        "gait: {name: backward, amplitude: 8.0, phase_duration: 1.0, "
                        "periods: 5000}\n")
    proc = subprocess.Popen([str(fresh.venv / "bin" / "crawler-ros"), "simulate",
                             str(schedule), "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=fresh.env, cwd=tmp_path)
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.read(100).startswith(b"{")
    proc.stdout.close()  # what head does after its first lines
    assert proc.wait(timeout=60) == 141  # 128 + SIGPIPE, as a killed writer reports
    assert proc.stderr.read() == b""


NODES = ("crawler_sim", "crawler_gait", "crawler_recorder", "crawler_replay", "crawler_foxglove")


@pytest.mark.parametrize("script", NODES)
def test_node_scripts_answer_help_and_name_the_ros_extra(fresh: FreshInstall, script: str,
                                                         tmp_path: Path) -> None:
    """Every console script explains itself without ROS, and says what it needs to run."""
    exe = str(fresh.venv / "bin" / script)
    for flag in ("--help", "-h"):
        res = subprocess.run([exe, flag], capture_output=True, text=True, timeout=60,
                             env=fresh.env, cwd=tmp_path)
        assert res.returncode == 0 and "Traceback" not in res.stderr, res.stdout + res.stderr
        assert script in res.stdout and "parameters" in res.stdout.lower(), res.stdout
    res = subprocess.run([exe], capture_output=True, text=True, timeout=60, env=fresh.env,
                         cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stdout + res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "pip install" in res.stderr, res.stderr
    assert not list(tmp_path.iterdir())  # nothing started, nothing written (no runs/)


def test_pip_extra_of_the_installed_package_resolves(fresh: FreshInstall) -> None:
    """The message says ``pip install 'crawler_ros[plot]'``: pip takes it for the installed
    distribution (no download of crawler_ros itself); a dry run shows what it would add."""
    res = subprocess.run([str(fresh.venv / "bin" / "python"), "-m", "pip", "install",
                          "--dry-run", "--no-deps", "crawler_ros[plot]"], capture_output=True,
                         text=True, timeout=120, env=fresh.env, cwd=fresh.base)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "already satisfied: crawler_ros" in res.stdout.replace("Requirement ", ""), res.stdout


def test_sweep_module_that_cannot_import_its_extra_still_answers(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """If ``cli/sweep.py`` itself imports dask (an extra) and dask is missing, ``crawler-ros``
    still starts, and ``sweep`` -- with any arguments, ``--help`` too -- says what to install."""
    import importlib.abc

    import crawler_ros.cli
    from crawler_ros.cli.main import build_parser, main

    class NoDask(importlib.abc.MetaPathFinder):
        def find_spec(self, name: str, path: object, target: object = None) -> None:
            if name == "crawler_ros.cli.sweep":
                raise ModuleNotFoundError("No module named 'dask'", name="dask")

    monkeypatch.setattr(sys, "meta_path", [NoDask(), *sys.meta_path])
    build_parser()  # the real sweep module, imported once ...
    monkeypatch.delitem(sys.modules, "crawler_ros.cli.sweep", raising=False)  # ... and gone
    monkeypatch.delattr(crawler_ros.cli, "sweep", raising=False)
    for args in (["sweep", "spec.yaml", "--out", "d"], ["sweep", "--help"]):
        assert main(args) == 2
        out = capsys.readouterr()
        assert (out.out, out.err) == ("", NEEDS_SWEEP + "\n"), args
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0 and "sweep" in capsys.readouterr().out


BLOCKED = '''
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, Block())
from crawler_ros.cli.main import main
sys.exit(main(sys.argv[1:]))
'''


def test_a_ros_install_without_mcap_still_simulates_and_says_what_to_install(
        tmp_path: Path) -> None:
    """A colcon install whose user skipped ``pip install mcap mcap-ros2-support``: the solver
    commands work, the bag commands say in one line what to install."""
    code = BLOCKED.format(blocked={"mcap", "mcap_ros2"})

    def cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-c", code, *map(str, args)],
                              capture_output=True, text=True, timeout=60, cwd=tmp_path)

    res = cli("simulate", ROOT / "config" / "demo_schedule.yaml")
    assert res.returncode == 0 and "displacement" in res.stdout, res.stdout + res.stderr
    for command in ("info", "resim", "export", "repair", "plot"):
        for args in ([command, tmp_path], [command, "--help"]):
            res = cli(*args)
            assert (res.returncode, res.stderr, res.stdout) == (
                2, f"crawler-ros {command} needs the Python package mcap: pip install mcap\n",
                ""), (args, res.stderr)
    assert cli("--help").returncode == 0
    res = cli("demo", "--output", tmp_path / "d")  # demo: the same line, nothing written
    assert res.returncode == 2 and "pip install" in res.stderr and len(
        res.stderr.splitlines()) == 1, res.stderr
    assert not list(tmp_path.iterdir())
