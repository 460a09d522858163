"""The one document reader (crawler_ros.documents) and its callers: every refusal is one
line, whatever the file is."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from crawler_ros.documents import DocumentError, Policy, load, parse_json, parse_yaml, read_text
from crawler_ros.model import ModelError, load_scenario
from crawler_ros.model.scenario import load_schedule_file
from crawler_ros.sweep.spec import SpecError, load_sweep

POLICY = Policy("doc", 1000, 100, 8)


@pytest.mark.parametrize("text", ["a: 1\nb: 2\na: 3\n", "{a: 1, a: 1}\n",
                                  "x:\n  - {k: 1, j: 2, k: 3}\n"])
def test_a_duplicate_yaml_key_is_refused(text: str) -> None:
    with pytest.raises(DocumentError, match="duplicate key"):
        parse_yaml(text, POLICY)


def test_a_duplicate_json_key_is_refused() -> None:
    with pytest.raises(DocumentError, match="duplicate key 'a'"):
        parse_json('{"a": 1, "b": {"c": 2}, "a": 3}', POLICY)


@pytest.mark.parametrize("parse,text", [(parse_json, '{"repeat": 1' + "0" * 4000 + "}"),
                                        (parse_yaml, "repeat: 1" + "0" * 400 + "\n")])
def test_integers_beyond_64_bits_are_refused(parse: object, text: str) -> None:
    big = Policy("doc", 10_000, 100, 8)
    with pytest.raises(DocumentError, match="beyond 64 bits"):
        parse(text, big)  # type: ignore[operator]
    assert parse('{"n": 9223372036854775807}' if parse is parse_json  # type: ignore[operator]
                 else "n: 9223372036854775807\n", big) == {"n": 2**63 - 1}


def test_reads_are_bounded_and_regular_files_only(tmp_path: Path) -> None:
    with pytest.raises(DocumentError, match="not a regular file"):
        read_text("/dev/zero", POLICY)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(DocumentError, match="not a regular file"):
        read_text(fifo, POLICY)  # opened without blocking, refused without reading
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * 1001)
    with pytest.raises(DocumentError, match="larger than 1,000 bytes"):
        read_text(big, POLICY)
    link = tmp_path / "link.yaml"
    link.symlink_to(big)
    with pytest.raises(DocumentError, match="a symlink"):
        read_text(link, POLICY, follow_symlinks=False)


def test_json_and_yaml_by_suffix(tmp_path: Path) -> None:
    (tmp_path / "a.json").write_text('{"x": [1, 2.5]}')
    (tmp_path / "a.yaml").write_text("x: [1, 2.5e0]\n")
    assert load(tmp_path / "a.json", POLICY) == load(tmp_path / "a.yaml", POLICY)


@pytest.mark.parametrize("call", [
    lambda p: load_scenario(p), lambda p: load_schedule_file(p, 2), lambda p: load_sweep(p)])
def test_every_caller_refuses_dev_zero_and_duplicates(tmp_path: Path, call: object) -> None:
    with pytest.raises((ModelError, SpecError), match="not a regular file"):
        call(Path("/dev/zero"))  # type: ignore[operator]
    dup = tmp_path / "dup.yaml"
    dup.write_text("periods: 3\nperiods: 4\n")
    with pytest.raises((ModelError, SpecError), match="duplicate key 'periods'"):
        call(dup)  # type: ignore[operator]
