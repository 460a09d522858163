"""Hostile input without ROS: a bag that names a Python module, metadata that points out of
the bag, planted lock-file symlinks, formula injection. Every file is made in tmp_path."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from cli_helpers import (
    ROOT,
    cli,
    crawler_bag,
    mcap_file,
    one_line_error,
    string_bag,
    string_cdr,
)
from mcap.records import Channel, DataEnd, Footer, Header, Message, Schema

from crawler_ros.bag import BagError, BagReader, MessageDefinitionError, message_definition
from crawler_ros.bag.msgdefs import check_schema, interface_type
from crawler_ros.cli.bagtools import cell
from crawler_ros.ros_env import Domain, LockFileError

# -- a bag never chooses what is imported ----------------------------------------------------

@pytest.mark.parametrize("name", [
    "this", "this/msg/Zen", "os/msg/Path", "std_msgs/msg/nope", "std_msgs/msg/Missing",
    "../std_msgs/msg/String", "std_msgs/srv/String", "Std_msgs/msg/String",
    "std_msgs/msg/String; import os", "evilpkg/msg/Evil", "x" * 300])
def test_type_names_outside_the_ament_index_are_refused(name: str) -> None:
    with pytest.raises(MessageDefinitionError):
        interface_type(name)


def test_message_class_imports_nothing_a_bag_names(tmp_path: Path) -> None:
    """In a fresh process whose working directory holds a planted package (what
    ``python -m`` puts first on sys.path): neither the planted module nor ``this`` runs."""
    marker = tmp_path / "ran"
    for pkg in ("evilpkg", "std_msgs"):  # a new name, and one shadowing a real package
        (tmp_path / pkg / "msg").mkdir(parents=True)
        (tmp_path / pkg / "__init__.py").write_text(
            f"open({str(marker)!r}, 'a').write('{pkg}')\n")
        (tmp_path / pkg / "msg" / "__init__.py").write_text(
            f"open({str(marker)!r}, 'a').write('{pkg}.msg')\nclass Evil: pass\n")
    code = ("import sys\n"
            "from crawler_ros.nodes.message_types import message_class\n"
            "from crawler_ros.bag import MessageDefinitionError\n"
            "for name in ('this/msg/Zen', 'evilpkg/msg/Evil', 'std_msgs/msg/String'):\n"
            "    try:\n"
            "        message_class(name)\n"
            "        print('accepted', name)\n"
            "    except MessageDefinitionError as e:\n"
            "        print('refused', name, '|', e)\n"
            "print('this' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, timeout=60,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("refused this/msg/Zen")
    assert lines[1].startswith("refused evilpkg/msg/Evil")
    # the real std_msgs is in the ament index, but the one found first is the planted copy
    assert lines[2].startswith("refused std_msgs/msg/String") and "not installed in a ROS" \
        in lines[2]
    assert lines[3] == "False"
    assert "Beautiful is better than ugly" not in out.stdout
    assert not marker.exists()


def test_a_schema_that_does_not_match_the_installed_type_is_refused() -> None:
    ours = message_definition("sensor_msgs/msg/JointState")
    check_schema("sensor_msgs/msg/JointState", ours)
    forged = ours.replace("float64[] position", "float32[] position")
    with pytest.raises(MessageDefinitionError, match="does not match"):
        check_schema("sensor_msgs/msg/JointState", forged)
    with pytest.raises(MessageDefinitionError, match="does not match"):
        check_schema("sensor_msgs/msg/JointState", "string data\n")
    # the same fields written differently (comments, spacing, pkg/msg/Type) still match
    same = "\n".join(f"  {line}   # note" for line in ours.splitlines()
                     if line.strip() and not line.startswith("#"))
    check_schema("sensor_msgs/msg/JointState", same.replace("std_msgs/Header",
                                                            "std_msgs/msg/Header"))


# -- metadata.yaml points only inside the bag ------------------------------------------------

def _meta(bag: Path, files: list[object], **extra: object) -> None:
    (bag / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap", "relative_file_paths": files, **extra}}))


@pytest.mark.parametrize("listed", ["/etc/passwd", "../other/other_0.mcap", "sub/run_0.mcap",
                                    "..", "", 7, None])
def test_metadata_cannot_point_outside_the_bag(tmp_path: Path, listed: object) -> None:
    string_bag(tmp_path / "other", 5)
    bag = tmp_path / "run"
    string_bag(bag, 5)
    _meta(bag, [listed])
    with pytest.raises(BagError, match="plain file name|not a list"):
        BagReader(bag)
    err = one_line_error(cli("info", str(bag)))
    assert "root:x" not in err  # nothing of /etc/passwd is ever shown


def test_a_symlink_out_of_the_bag_is_refused(tmp_path: Path) -> None:
    string_bag(tmp_path / "other", 5)
    bag = tmp_path / "run"
    string_bag(bag, 5)
    (bag / "link.mcap").symlink_to(tmp_path / "other" / "other_0.mcap")
    _meta(bag, ["link.mcap"])
    with pytest.raises(BagError, match="symlink out of the bag"):
        BagReader(bag)


def test_a_metadata_symlink_is_not_followed(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    string_bag(bag, 5)
    (bag / "metadata.yaml").unlink()
    (bag / "metadata.yaml").symlink_to("/etc/passwd")
    err = one_line_error(cli("info", str(bag)))
    assert "a symlink (refused)" in err and "root:x" not in err


def test_a_file_listed_twice_is_read_once(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    string_bag(bag, 5, topic="/state/regime")
    _meta(bag, ["run_0.mcap", "run_0.mcap", "./run_0.mcap".lstrip("./")])
    assert len(BagReader(bag).files) == 1
    assert len(list(BagReader(bag).messages())) == 5


@pytest.mark.parametrize("text", ["::: not yaml", "[1, 2]", "rosbag2_bagfile_information: 3",
                                  "rosbag2_bagfile_information: {version: x}",
                                  "a: &a [*a, *a]"])
def test_malformed_metadata_is_one_line(tmp_path: Path, text: str) -> None:
    bag = tmp_path / "run"
    string_bag(bag, 5)
    (bag / "metadata.yaml").write_text(text)
    one_line_error(cli("info", str(bag)))


def test_huge_metadata_is_refused_before_parsing(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    string_bag(bag, 5)
    (bag / "metadata.yaml").write_text("x: " + "y" * (5 << 20))
    assert "larger than" in one_line_error(cli("info", str(bag)))


def test_a_message_on_an_undefined_channel(tmp_path: Path) -> None:
    f = mcap_file(tmp_path / "x.mcap", [
        Header("ros2", "x"), Schema(id=1, name="std_msgs/msg/String", encoding="ros2msg",
                                   data=b"string data"),
        Channel(1, "/state/regime", "cdr", {}, 1),
        Message(channel_id=9, log_time=1, data=b"", publish_time=1, sequence=0),
        DataEnd(0), Footer(0, 0, 0)])
    with pytest.raises(BagError, match="never defines"):
        list(BagReader(f).messages())


# -- lock files ------------------------------------------------------------------------------

def test_lock_files_never_follow_a_planted_symlink(tmp_path: Path) -> None:
    locks = tmp_path / "locks"
    locks.mkdir(mode=0o700)
    victim = tmp_path / "precious"
    victim.write_text("keep me")
    for d in range(10, 100):  # every name but one is a planted symlink
        if d != 42:
            (locks / f"{d}.lock").symlink_to(victim)
    domain = Domain(lock_dir=locks, domains=range(10, 100))
    try:
        assert domain.id == 42
    finally:
        domain.close()
    assert victim.read_text() == "keep me"
    (locks / "42.lock").unlink()
    (locks / "42.lock").symlink_to(victim)
    with pytest.raises(RuntimeError, match="no free ROS_DOMAIN_ID"):
        Domain(lock_dir=locks, domains=range(10, 100))
    assert victim.read_text() == "keep me"


def test_an_existing_lock_file_is_not_truncated(tmp_path: Path) -> None:
    locks = tmp_path / "locks"
    locks.mkdir(mode=0o700)
    for d in range(10, 100):
        (locks / f"{d}.lock").write_text("old")
    domain = Domain(lock_dir=locks, domains=range(10, 100))
    domain.close()
    assert {(locks / f"{d}.lock").read_text() for d in range(10, 100)} == {"old"}


def test_a_lock_dir_others_can_write_or_a_symlinked_one_is_refused(tmp_path: Path) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    with pytest.raises(LockFileError, match="writable by others"):
        Domain(lock_dir=shared)
    real = tmp_path / "real"
    real.mkdir(mode=0o700)
    (tmp_path / "link").symlink_to(real)
    with pytest.raises(LockFileError, match="not a directory of ours"):
        Domain(lock_dir=tmp_path / "link")
    fresh = tmp_path / "fresh"
    Domain(lock_dir=fresh).close()
    assert fresh.stat().st_mode & 0o777 == 0o700


# -- CSV cells -------------------------------------------------------------------------------

def test_csv_cells_are_neutralised_against_formulas() -> None:
    assert cell("=cmd|' /C calc'!A0") == "'=cmd|' /C calc'!A0"
    for text in ("+1", "-+0", "@SUM(A1)", "\tx", "\rx"):
        assert cell(text) == "'" + text
    assert cell("0+-") == "0+-" and cell("plain") == "plain"
    assert cell(-1.5) == "-1.5" and cell(-3) == -3 and cell(0.1) == "0.1"  # numbers stay


def test_regime_garbage_is_refused_not_exported(tmp_path: Path) -> None:
    bag = crawler_bag(tmp_path / "run", regime="=cmd|' /C calc'!A0")
    err = one_line_error(cli("export", str(bag), "--csv", str(tmp_path / "csv")))
    assert "state/regime" in err
    assert not (tmp_path / "csv").exists()


def test_info_shows_no_control_characters(tmp_path: Path) -> None:
    from crawler_ros.bag import BagWriter

    w = BagWriter(tmp_path / "run")
    w.add_topic("/evil\x1b[2Jtopic", "std_msgs/msg/String")
    w.write("/evil\x1b[2Jtopic", string_cdr("x"), 1)
    w.close()
    out = cli("info", str(tmp_path / "run"))
    assert out.returncode == 0 and "\x1b" not in out.stdout and "/evil?[2Jtopic" in out.stdout
