"""The offline tools without ROS: one time base, the crawler found by itself, never an empty
output with exit 0, crafted state messages in one line, help texts. Bags are made in
tmp_path from the exact solver, serialized by rosbags."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from cli_helpers import MODEL, cli, crawler_bag, joint_cdr, one_line_error, string_cdr

from crawler_ros import dialect
from crawler_ros.bag import BagWriter, QosProfile
from crawler_ros.model import Crawler, CrawlerParams


def rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_export_is_on_the_simulations_time_base(tmp_path: Path) -> None:
    bag = crawler_bag(tmp_path / "run")
    out = cli("export", str(bag), "--csv", str(tmp_path / "csv"))
    assert out.returncode == 0, out.stderr
    stamps = [k * 10_000_000 for k in range(30)]
    for name in ("legs", "segments", "regime"):
        table = rows(tmp_path / "csv" / f"{name}.csv")
        assert table[0][0] == "stamp_ns"
        assert [int(r[0]) for r in table[1:]] == stamps, name
    regime = rows(tmp_path / "csv" / "regime.csv")
    assert regime[1][1] == "000" and all(len(r[1].lstrip("'")) == 3 for r in regime[1:])


def test_plot_has_one_time_axis(tmp_path: Path) -> None:
    from crawler_ros.analysis import load_run

    run = load_run(crawler_bag(tmp_path / "run"))
    assert [s for s, _c in run.regime] == [s for s, *_ in run.legs]  # the same ticks
    assert run.start_ns == 0
    out = cli("plot", str(tmp_path / "run"), "-o", str(tmp_path / "run.png"))
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "run.png").stat().st_size > 10_000


@pytest.mark.parametrize("suffix,magic", [(".png", b"\x89PNG"), (".pdf", b"%PDF"),
                                          (".svg", b"<?xml")])
def test_plot_of_a_schedule_file_in_every_format(tmp_path: Path, suffix: str,
                                                 magic: bytes) -> None:
    import json

    from crawler_ros.analysis import run_of_scenario
    from crawler_ros.model import load_scenario

    schedule = tmp_path / "three.yaml"
    schedule.write_text("crawler: {stiffness: [1.0, 1.0, 1.0], rest_length: [1.0, 1.0, 1.0], "
                        "friction_forward: 1.0, friction_backward: 2.5}\n"
                        "gait: {name: lean, amplitude: 10.0, phase_duration: 1.0, "
                        "periods: 2}\n")
    figure = tmp_path / f"fig{suffix}"
    out = cli("plot", str(schedule), "-o", str(figure), "--dpi", "300")
    assert out.returncode == 0, out.stderr
    assert figure.read_bytes()[:len(magic)] == magic
    # the plotted vertices are the exact run: its end is simulate's end
    run = run_of_scenario(load_scenario(schedule))
    final = json.loads(cli("simulate", str(schedule), "--json").stdout)
    assert run.legs[-1][1] == final["legs"] and run.legs[0][1] == [0.0, 1.0, 2.0, 3.0]
    assert len(run.legs) == len(run.regime) == len(run.segments) > final["event_count"] / 4
    # never over an existing figure, a name as given or refused, a bounded --dpi
    again = cli("plot", str(schedule), "-o", str(figure))
    assert again.returncode == 2 and "exists" in one_line_error(again)
    assert cli("plot", str(schedule), "-o", str(figure), "--force").returncode == 0
    bare = cli("plot", str(schedule), "-o", str(tmp_path / "bare"))
    assert bare.returncode == 2 and "ending in .png" in one_line_error(bare)
    assert not (tmp_path / "bare").exists() and not (tmp_path / "bare.png").exists()
    assert cli("plot", str(schedule), "-o", str(tmp_path / "x.png"), "--dpi",
               "100000").returncode == 2


def test_a_namespaced_crawler_is_found_by_itself(tmp_path: Path) -> None:
    bag = crawler_bag(tmp_path / "run", ("/robot1",))
    out = cli("export", str(bag), "--csv", str(tmp_path / "csv"))
    assert out.returncode == 0, out.stderr
    assert len(rows(tmp_path / "csv" / "legs.csv")) == 31
    assert cli("plot", str(bag), "-o", str(tmp_path / "a.png")).returncode == 0
    res = cli("resim", str(bag))
    assert res.returncode == 0 and "largest deviation legs 0, tension 0" in res.stdout


def test_several_crawlers_ask_for_a_namespace(tmp_path: Path) -> None:
    bag = crawler_bag(tmp_path / "run", ("/robot1", "/robot2"))
    for args in (["export", str(bag), "--csv", str(tmp_path / "csv")], ["resim", str(bag)],
                 ["plot", str(bag), "-o", str(tmp_path / "p.png")]):
        err = one_line_error(cli(*args))
        assert "2 crawlers in the bag (/robot1, /robot2): choose one with --namespace" in err
    assert not (tmp_path / "csv").exists() and not (tmp_path / "p.png").exists()
    out = cli("export", str(bag), "--namespace", "robot2", "--csv", str(tmp_path / "csv"))
    assert out.returncode == 0 and len(rows(tmp_path / "csv" / "legs.csv")) == 31
    err = one_line_error(cli("resim", str(bag), "--namespace", "/robot3"))
    assert "no crawler under /robot3" in err


def test_no_command_writes_empty_output(tmp_path: Path) -> None:
    bag = tmp_path / "other"
    w = BagWriter(bag)
    w.add_topic("/chatter", "std_msgs/msg/String")
    w.write("/chatter", string_cdr("hi"), 1)
    w.close()
    only_model = tmp_path / "model_only"
    w = BagWriter(only_model)
    w.add_topic("/state/model", "std_msgs/msg/String")
    w.write("/state/model", string_cdr(dialect.model_text(MODEL)), 1)
    w.close()
    for b in (bag, only_model):
        for args in (["export", str(b), "--csv", str(tmp_path / "csv")], ["resim", str(b)],
                     ["plot", str(b), "-o", str(tmp_path / "p.png")]):
            one_line_error(cli(*args))
    assert not (tmp_path / "csv").exists() and not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("kind,value", [
    ("model", "{"), ("model", "[1, 2]"), ("model", '{"stiffness": "x"}'),
    ("model", '{"stiffness": [NaN, 1], "rest_length": [1, 1], "friction_forward": [1], '
              '"friction_backward": [1.5]}'),
    ("regime", "xyz"), ("regime", ""), ("regime", "0000"), ("legs_width", 2)])
def test_crafted_state_messages_are_one_line(tmp_path: Path, kind: str, value: object) -> None:
    bag = crawler_bag(tmp_path / "run", **{kind: value})  # type: ignore[arg-type]
    for args in (["export", str(bag), "--csv", str(tmp_path / "csv")], ["resim", str(bag)],
                 ["plot", str(bag), "-o", str(tmp_path / "p.png")]):
        one_line_error(cli(*args))
    assert not (tmp_path / "csv").exists()


def test_export_never_overwrites_and_writes_all_or_nothing(tmp_path: Path) -> None:
    bag = crawler_bag(tmp_path / "run")
    (tmp_path / "csv").mkdir()
    (tmp_path / "csv" / "regime.csv").write_text("precious")
    err = one_line_error(cli("export", str(bag), "--csv", str(tmp_path / "csv")))
    assert "regime.csv" in err and "not overwriting" in err
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == ["regime.csv"]
    assert (tmp_path / "csv" / "regime.csv").read_text() == "precious"


def test_a_killed_recording_in_info_is_one_line_with_the_hint(tmp_path: Path) -> None:
    import os

    bag = crawler_bag(tmp_path / "run")
    (bag / "metadata.yaml").unlink()
    f = bag / "run_0.mcap"
    os.truncate(f, f.stat().st_size // 2)
    for command in ("info", "resim", "export", "plot"):
        extra = {"export": ["--csv", str(tmp_path / "csv")],
                 "plot": ["-o", str(tmp_path / "p.png")]}.get(command, [])
        err = one_line_error(cli(command, str(bag), *extra))
        assert err.endswith(f"the bag is incomplete (the recorder was killed?): "
                            f"`crawler-ros repair {bag}` completes it"), err


@pytest.mark.parametrize("command", ["plot", "resim", "export", "info", "repair"])
def test_help_texts(command: str) -> None:
    out = cli(command, "--help")
    assert out.returncode == 0
    assert "example" in out.stdout and f"crawler-ros {command} runs/" in out.stdout
    assert len(out.stdout.splitlines()) > 8


def test_resim_detects_a_tampered_recording(tmp_path: Path) -> None:
    """One leg position forged by 1e-6 in a run of the exact solver: resim fails."""
    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    w = BagWriter(tmp_path / "forged")
    for t in ("/state/legs", "/state/segments"):
        w.add_topic(t, "sensor_msgs/msg/JointState", [QosProfile()])
    for k in range(50):
        ns = k * 10_000_000
        if k:
            crawler.advance((0.0, -3.0), 0.01)
        legs = list(crawler.legs)
        if k == 40:
            legs[2] += 1e-6  # a forged leg position
        for topic, pos, vel, eff in (("/state/legs", legs, [0.0] * 3, [0.0] * 3),
                                     ("/state/segments", crawler.eps,
                                      [0.0, -3.0] if k else [0.0, 0.0], crawler.tension)):
            w.write(topic, joint_cdr(ns, [""] * len(pos), list(pos), vel, list(eff)), ns)
    w.close()
    out = cli("resim", str(tmp_path / "forged"))
    assert out.returncode == 1 and "FAIL" in out.stdout, out.stdout
