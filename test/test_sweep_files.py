"""A sweep's files in hostile hands: tampered, foreign, planted or symlinked chunks and
results; the atlas's output rules; a merge whose memory does not grow with the sweep.

Every refusal is one line on stderr that names the file and says what to do, and doing it
(deleting the named file) gives the same results as a fresh run, compared value by value.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from crawler_ros.cli.main import main as cli_main  # noqa: E402
from crawler_ros.sweep import SweepDir, load_sweep  # noqa: E402
from crawler_ros.sweep.compute import compute_chunk  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BASE = """crawler: {stiffness: 1.0, rest_length: 1.0, friction_forward: 1.0,
          friction_backward: 1.5}
gait: {name: backward, amplitude: 6.0, phase_duration: 1.0}
periods: 10
chunk_points: 4
"""
#: Two SPECs of the same shape (4 chunks of 4 points), different points: chunk files of one
#: have the other's names, row counts and columns.
SPEC = BASE + "vary:\n  gait: [backward, forward]\n  amplitude: {from: 1, to: 8, count: 8}\n"
OTHER = SPEC.replace("count: 8}", "count: 8, log: true}")


def sweep_dir(tmp_path: Path, name: str, text: str, chunks: range) -> Path:
    """A sweep directory of ``text`` holding the chunks ``chunks`` (as an interrupted run)."""
    spec = tmp_path / f"{name}.yaml"
    spec.write_text(text)
    sweep, raw = load_sweep(spec)
    d = SweepDir(tmp_path / name, sweep, raw)
    try:
        for k in chunks:
            d.write_chunk(k, compute_chunk(sweep, k))
    finally:
        d.close()
    return tmp_path / name


def sweep(tmp_path: Path, name: str, *args: str, text: str = SPEC) -> int:
    spec = tmp_path / f"{name}.yaml"
    spec.write_text(text)
    return cli_main(["sweep", str(spec), "--out", str(tmp_path / name), "--workers", "1",
                     *args])


def one_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The one error line (after, at most, the line that says a resume starts)."""
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines and sum("error" in line for line in lines) == 1, lines
    assert lines[:-1] in ([], [lines[0]]) and all("resuming" in x for x in lines[:-1]), lines
    return lines[-1]


def results(path: Path) -> dict[str, list]:
    return pq.read_table(path / "results.parquet").to_pydict()


def same(a: dict[str, list], b: dict[str, list]) -> bool:
    def eq(x: object, y: object) -> bool:
        return x == y or (x != x and y != y)  # noqa: PLR0124 - NaN test

    return list(a) == list(b) and all(len(a[c]) == len(b[c]) and all(
        eq(x, y) for x, y in zip(a[c], b[c])) for c in a)


@pytest.fixture
def fresh(tmp_path: Path) -> dict[str, list]:
    """The results of SPEC, from a fresh directory (what every repaired run must equal)."""
    assert sweep(tmp_path, "fresh", "--no-atlas") == 0
    return results(tmp_path / "fresh")


# -- chunks ----------------------------------------------------------------------------------


def _scale_results(path: Path, _tmp: Path) -> None:
    """Right name, rows and points; one result column doubled (and rewritten by pyarrow)."""
    t = pq.read_table(path)
    i = t.schema.get_field_index("displacement_per_period")
    t = t.set_column(i, t.schema.field(i), pa.compute.multiply(t.column(i), 2.0))
    pq.write_table(t, path, compression="zstd")


def _foreign(path: Path, tmp: Path) -> None:
    """Another SPEC's chunk of the same number: right name, row count and columns."""
    other = sweep_dir(tmp, "foreign", OTHER, range(4))
    shutil.copyfile(other / "chunks" / path.name, path)


def _other_chunk(path: Path, _tmp: Path) -> None:
    """This sweep's chunk 0, under chunk 1's name."""
    shutil.copyfile(path.with_name("part-00000.parquet"), path)


def _garbage(path: Path, _tmp: Path) -> None:
    path.write_bytes(b"PAR1" + b"\0" * (path.stat().st_size - 8) + b"PAR1")


def _symlink(path: Path, tmp: Path) -> None:
    other = sweep_dir(tmp, "foreign", OTHER, range(4))
    path.unlink()
    path.symlink_to(other / "chunks" / path.name)


def _planted(path: Path, tmp: Path) -> None:
    """A chunk file that this sweep never wrote (its number was not computed yet)."""
    other = sweep_dir(tmp, "foreign", OTHER, range(4))
    path.unlink()
    planted = path.with_name("part-00003.parquet")
    shutil.copyfile(other / "chunks" / planted.name, planted)


TAMPER: dict[str, tuple[Callable[[Path, Path], None], str, int]] = {
    "values changed": (_scale_results, "differs from the chunk this sweep wrote", 1),
    "another SPEC's chunk": (_foreign, "differs from the chunk this sweep wrote", 1),
    "another chunk of this sweep": (_other_chunk, "differs from the chunk this sweep wrote", 1),
    "garbage": (_garbage, "differs from the chunk this sweep wrote", 1),
    "a symlink": (_symlink, "is a symbolic link, not the chunk this sweep wrote", 1),
    "planted": (_planted, "is not the chunk this sweep wrote (no digest of it", 3),
}


@pytest.mark.parametrize("case", sorted(TAMPER))
def test_a_tampered_or_foreign_chunk_is_named_and_never_merged(
        case: str, tmp_path: Path, fresh: dict[str, list],
        capsys: pytest.CaptureFixture[str]) -> None:
    tamper, reason, bad = TAMPER[case]
    out = sweep_dir(tmp_path, "out", SPEC, range(2))  # chunks 0 and 1 of 4: interrupted
    tamper(out / "chunks" / "part-00001.parquet", tmp_path)
    named = out / "chunks" / f"part-{bad:05d}.parquet"
    assert sweep(tmp_path, "out", "--no-atlas") == 2
    err = one_line(capsys)
    assert reason in err and str(named) in err and f"delete it to recompute chunk {bad}" in err
    assert not (out / "results.parquet").exists()
    named.unlink()  # what the line says to do
    assert sweep(tmp_path, "out", "--no-atlas") == 0
    assert same(results(out), fresh)


def test_a_chunk_with_a_forged_digest_is_caught_by_its_varied_columns(
        tmp_path: Path, fresh: dict[str, list], capsys: pytest.CaptureFixture[str]) -> None:
    """Digest checks aside (a forged or copied ledger line), a chunk whose point or varied
    columns are not the SPEC's values, recomputed from the SPEC, is refused."""
    out = sweep_dir(tmp_path, "out", SPEC, range(4))
    other = sweep_dir(tmp_path, "foreign", OTHER, range(4))
    part = out / "chunks" / "part-00002.parquet"
    shutil.copyfile(other / "chunks" / part.name, part)
    with open(out / "digests.sha256", "a") as f:  # forged: the foreign file's own digest
        f.write(f"{hashlib.sha256(part.read_bytes()).hexdigest()}  chunks/{part.name}\n")
    assert sweep(tmp_path, "out", "--no-atlas") == 2
    err = one_line(capsys)
    assert f"{part} holds other points than this SPEC's (column amplitude differs)" in err
    assert "delete it to recompute chunk 2" in err and not (out / "results.parquet").exists()
    part.unlink()
    assert sweep(tmp_path, "out", "--no-atlas") == 0 and same(results(out), fresh)


def test_several_bad_chunks_are_counted_in_the_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = sweep_dir(tmp_path, "out", SPEC, range(3))
    for k in range(3):
        _garbage(out / "chunks" / f"part-{k:05d}.parquet", tmp_path)
    assert sweep(tmp_path, "out", "--no-atlas") == 2
    err = one_line(capsys)
    assert "part-00000.parquet" in err and "(and 2 more bad chunk files)" in err


def test_a_chunk_of_another_number_or_name_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = sweep_dir(tmp_path, "out", SPEC, range(1))
    (out / "chunks" / "part-000001.parquet").write_bytes(b"x")  # chunk 1, misspelt
    assert sweep(tmp_path, "out", "--no-atlas") == 2
    assert "part-000001.parquet is not a chunk of this sweep; delete it" in one_line(capsys)


def test_a_chunks_directory_that_is_a_symlink_is_not_followed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = sweep_dir(tmp_path, "out", SPEC, range(2))
    other = sweep_dir(tmp_path, "foreign", OTHER, range(4))
    shutil.rmtree(out / "chunks")
    (out / "chunks").symlink_to(other / "chunks")
    before = sorted(p.name for p in (other / "chunks").iterdir())
    assert sweep(tmp_path, "out", "--no-atlas") == 2
    assert f"{out / 'chunks'} is not a directory (a symbolic link?); not followed" in \
        one_line(capsys)
    assert sorted(p.name for p in (other / "chunks").iterdir()) == before


@pytest.mark.parametrize("ledger", ["missing", "garbled", "a symlink"])
def test_an_unreadable_ledger_is_one_line(ledger: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = sweep_dir(tmp_path, "out", SPEC, range(2))
    path = out / "digests.sha256"
    if ledger == "missing":
        path.unlink()
    elif ledger == "garbled":
        path.write_text("not a digest line\n" + path.read_text())
    else:
        shutil.copyfile(path, tmp_path / "elsewhere")
        path.unlink()
        path.symlink_to(tmp_path / "elsewhere")
    assert sweep(tmp_path, "out", "--no-atlas") == 2
    err = one_line(capsys)
    assert str(path) in err and "move" in err and "away and run again" in err


def test_a_torn_last_ledger_line_loses_nothing(tmp_path: Path, fresh: dict[str, list]) -> None:
    """A kill in the middle of appending a digest: the line is ignored, its chunk (not yet
    renamed into place when the line was being written) is computed again."""
    out = sweep_dir(tmp_path, "out", SPEC, range(2))
    with open(out / "digests.sha256", "a") as f:
        f.write("0123abc")
    assert sweep(tmp_path, "out", "--no-atlas") == 0 and same(results(out), fresh)


# -- results ---------------------------------------------------------------------------------


def _results_symlink(out: Path, tmp: Path) -> None:
    other = sweep_dir(tmp, "foreign", OTHER, range(4))
    assert sweep(tmp, "foreign", "--no-atlas", text=OTHER) == 0
    (out / "results.parquet").unlink()
    (out / "results.parquet").symlink_to(other / "results.parquet")


def _results_foreign(out: Path, tmp: Path) -> None:
    sweep_dir(tmp, "foreign", OTHER, range(4))
    assert sweep(tmp, "foreign", "--no-atlas", text=OTHER) == 0
    shutil.copyfile(tmp / "foreign" / "results.parquet", out / "results.parquet")


def _results_planted(out: Path, tmp: Path) -> None:
    """results.parquet appears in an interrupted directory: never taken as complete."""
    shutil.rmtree(out)
    sweep_dir(tmp, "out", SPEC, range(2))
    shutil.copyfile(tmp / "fresh" / "results.parquet", out / "results.parquet")


RESULTS = {"a symlink": (_results_symlink, "is a symbolic link, not the results file"),
           "another SPEC's": (_results_foreign, "differs from the results file this sweep"),
           "planted": (_results_planted, "is not the results file this sweep wrote")}


@pytest.mark.parametrize("case", sorted(RESULTS))
def test_results_count_as_complete_only_once_read_and_checked(
        case: str, tmp_path: Path, fresh: dict[str, list],
        capsys: pytest.CaptureFixture[str]) -> None:
    plant, reason = RESULTS[case]
    assert sweep(tmp_path, "out", "--no-atlas") == 0
    out = tmp_path / "out"
    plant(out, tmp_path)
    target = (out / "results.parquet").resolve().read_bytes()
    capsys.readouterr()
    assert sweep(tmp_path, "out", "--no-atlas") == 2
    err = one_line(capsys)
    assert reason in err and str(out / "results.parquet") in err
    assert "delete it and run again" in err and "is complete" not in err
    assert (out / "results.parquet").resolve().read_bytes() == target  # left as it was
    (out / "results.parquet").unlink()
    assert sweep(tmp_path, "out", "--no-atlas") == 0 and same(results(out), fresh)


def test_a_complete_directory_is_checked_then_reported_complete(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sweep(tmp_path, "out", "--no-atlas") == 0
    out = tmp_path / "out"
    assert not list((out / "chunks").iterdir())  # merged: the chunks and their digests go
    assert re.fullmatch(r"[0-9a-f]{64}  results\.parquet\n", (out / "digests.sha256").read_text())
    r = subprocess.run(["sha256sum", "-c", "digests.sha256"], cwd=out, capture_output=True,
                       text=True, check=False)
    assert r.returncode == 0 and "results.parquet: OK" in r.stdout  # the standard tool reads it
    capsys.readouterr()
    assert sweep(tmp_path, "out", "--no-atlas") == 0
    assert "is complete (16 points)" in capsys.readouterr().err


# -- the merge -------------------------------------------------------------------------------


def _merge_figures(points: int) -> dict[str, float]:
    r = subprocess.run([sys.executable, "-m", "bench.merge", "--points", str(points)],
                       capture_output=True, text=True, timeout=600, check=False, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    peak = re.search(r"peak RSS of the merge: (\d+) MB \([\d.]+ s; (\d+) row groups", r.stdout)
    table = re.search(r"(\d+) MB as an Arrow table", r.stdout)
    assert peak and table, r.stdout
    return {"peak": float(peak.group(1)), "row_groups": float(peak.group(2)),
            "table": float(table.group(1))}


def test_merge_memory_does_not_grow_with_the_sweep() -> None:
    """bench.merge at 600k and 2.4M synthetic points (both past one row group): the
    results grow by about 160 MB as an Arrow table, the merge's peak memory by a small part
    of it. A merge that holds every chunk at once grows by the table at the least (and twice
    that to combine them: the cause of the 9.4 GB at 50M points)."""
    small, large = _merge_figures(600_000), _merge_figures(2_400_000)
    grown = large["table"] - small["table"]
    assert grown > 120 and large["row_groups"] > small["row_groups"], (small, large)
    assert large["peak"] - small["peak"] < grown / 4, (small, large)


# -- the atlas -------------------------------------------------------------------------------


@pytest.fixture
def done(tmp_path: Path) -> Path:
    """A complete sweep directory, without maps."""
    pytest.importorskip("matplotlib")
    assert sweep(tmp_path, "out", "--no-atlas") == 0
    return tmp_path / "out"


def test_atlas_never_overwrites_without_force(done: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    fig = tmp_path / "mine.png"
    fig.write_bytes(b"my figure")
    capsys.readouterr()
    assert sweep(tmp_path, "out", "--atlas", str(fig)) == 2
    err = one_line(capsys)
    assert f"--atlas: {fig} exists; nothing is ever overwritten (--force replaces it)" in err
    assert fig.read_bytes() == b"my figure"
    assert sweep(tmp_path, "out", "--atlas", str(fig), "--force") == 0
    assert fig.read_bytes().startswith(b"\x89PNG")
    assert f", {fig}" in capsys.readouterr().out  # the name written is the one printed
    # the default DIR/atlas.png follows the same rule
    assert sweep(tmp_path, "out") == 0 and (done / "atlas.png").exists()
    capsys.readouterr()
    assert sweep(tmp_path, "out") == 2
    assert "atlas.png exists; nothing is ever overwritten" in one_line(capsys)
    assert not [p for p in tmp_path.rglob(".*") if p.name != ".lock"]  # no temporary left


def test_atlas_refused_before_any_point_is_computed(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    fig = tmp_path / "mine.png"
    fig.write_bytes(b"my figure")
    assert sweep(tmp_path, "new", "--atlas", str(fig)) == 2
    assert "exists" in one_line(capsys) and not (tmp_path / "new").exists()


@pytest.mark.parametrize("force", [False, True])
def test_atlas_never_follows_a_symlink(force: bool, done: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """A planted DIR/atlas.png symlink: refused; with --force the link itself is replaced
    (as every output of the package does); its target is never written."""
    target = tmp_path / "precious.txt"
    target.write_text("not yours")
    (done / "atlas.png").symlink_to(target)
    capsys.readouterr()
    assert sweep(tmp_path, "out", *(["--force"] if force else [])) == (0 if force else 2)
    if not force:
        assert f"{done / 'atlas.png'} exists; nothing is ever overwritten" in one_line(capsys)
        assert (done / "atlas.png").is_symlink()
    else:
        assert not (done / "atlas.png").is_symlink()
        assert (done / "atlas.png").read_bytes().startswith(b"\x89PNG")
    assert target.read_text() == "not yours"


@pytest.mark.parametrize("name,reason", [
    ("figure", "a figure is written to a name ending in .png or .pdf or .svg"),  # was:
    ("a_dir", "a figure is written to a name ending in"),  # figure.png written, figure printed
    ("figure.parquet", "a figure is written to a name ending in"),
    ("a_dir.png", "is a directory; not replacing it"),
    ("missing/figure.png", "missing is not a directory"),
])
def test_atlas_name_is_used_as_given_or_refused(name: str, reason: str, done: Path,
                                                tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "a_dir").mkdir()
    (tmp_path / "a_dir.png").mkdir()
    fig = tmp_path / name
    capsys.readouterr()
    assert sweep(tmp_path, "out", "--atlas", str(fig), "--force") == 2
    err = one_line(capsys)
    assert reason in err and "--atlas" in err
    assert not list(tmp_path.glob("figure*")) and not list((tmp_path / "a_dir").iterdir())
    assert not list((tmp_path / "a_dir.png").iterdir())
    assert not (tmp_path / "a_dir.png.png").exists()


@pytest.mark.parametrize("suffix,magic", [(".pdf", b"%PDF"), (".svg", b"<?xml"),
                                          (".PNG", b"\x89PNG")])
def test_atlas_format_from_the_suffix_given(suffix: str, magic: bytes, done: Path,
                                            tmp_path: Path) -> None:
    fig = tmp_path / f"atlas{suffix}"
    assert sweep(tmp_path, "out", "--atlas", str(fig)) == 0
    assert fig.read_bytes().startswith(magic)
    assert [p.name for p in tmp_path.glob("atlas*")] == [fig.name]


def test_atlas_of_more_points_than_it_can_draw_is_refused_up_front(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from crawler_ros.cli.sweep import MAX_ATLAS_POINTS

    big = BASE + "vary:\n  friction_backward: {from: 1.1, to: 1.9, count: 3000}\n" \
                 "  amplitude: {from: 1, to: 8, count: 2000}\n"
    assert 3000 * 2000 > MAX_ATLAS_POINTS
    assert sweep(tmp_path, "big", text=big.replace("chunk_points: 4\n", "")) == 2
    err = one_line(capsys)
    assert "--atlas: the maps of 6,000,000 points" in err and "pass --no-atlas" in err
    assert not (tmp_path / "big").exists()


def test_an_interrupt_inside_a_parquet_write_leaves_nothing_to_say_later(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A signal that lands while pyarrow closes a chunk: the writer it left open closes itself
    at its ``__del__``; that write goes nowhere (its file was removed), no stderr traceback."""
    import gc

    import pyarrow.parquet as pq

    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC)
    sweep, raw = load_sweep(spec)
    d = SweepDir(tmp_path / "out", sweep, raw)
    real_close = pq.ParquetWriter.close
    calls: list[int] = []

    def interrupted_once(self: pq.ParquetWriter) -> None:
        calls.append(1)
        if len(calls) == 1:  # as the stop handler raises it, before the footer is written
            raise KeyboardInterrupt
        real_close(self)

    unraisable: list[object] = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    monkeypatch.setattr(pq.ParquetWriter, "close", interrupted_once)
    try:
        with pytest.raises(KeyboardInterrupt):
            d.write_chunk(0, compute_chunk(sweep, 0))
        gc.collect()  # the abandoned writer's __del__ runs its real close by now
    finally:
        d.close()
    assert len(calls) == 2 and unraisable == []
    assert not list((tmp_path / "out").rglob("*.parquet")) and not list(
        (tmp_path / "out").rglob(".part-*"))


def test_a_signal_just_as_a_chunk_file_is_created_leaves_no_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Python runs a signal handler right after a call returns: a stop raised just after
    ``os.open`` made the chunk's temporary file still removes it."""
    import os

    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC)
    sweep, raw = load_sweep(spec)
    d = SweepDir(tmp_path / "out", sweep, raw)
    real_open = os.open
    made: list[str] = []

    def open_then_interrupted(path: object, flags: int, mode: int = 0o777) -> int:
        fd = real_open(path, flags, mode)
        if ".part-" in str(path):
            made.append(str(path))
            os.close(fd)
            raise KeyboardInterrupt  # what the stop handler raises, before fd is stored
        return fd

    monkeypatch.setattr(os, "open", open_then_interrupted)
    try:
        with pytest.raises(KeyboardInterrupt):
            d.write_chunk(0, compute_chunk(sweep, 0))
    finally:
        monkeypatch.undo()
        d.close()
    assert len(made) == 1 and not Path(made[0]).exists()
    assert not list((tmp_path / "out" / "chunks").iterdir())


# -- the checkpoint --------------------------------------------------------------------------


@pytest.mark.parametrize("checkpoint", [0.0, 3600.0])
def test_chunks_are_held_within_the_checkpoint_and_merged_the_same(
        checkpoint: float, tmp_path: Path) -> None:
    """Within the checkpoint a finished chunk stays in memory (no file); with 0 each is
    stored when done. The results are the same bytes either way, and equal a resumed run's."""
    from crawler_ros.sweep import run_sweep

    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    spec_sweep, raw = load_sweep(spec)
    d = SweepDir(tmp_path / "out", spec_sweep, raw, checkpoint)
    try:
        run_sweep(d, 1)
        files = sorted(p.name for p in (tmp_path / "out" / "chunks").iterdir())
        assert files == ([] if checkpoint else [f"part-{k:05d}.parquet" for k in range(4)])
        assert d.held_points == (16 if checkpoint else 0)
        d.merge()
        assert d.held_points == 0
    finally:
        d.close()
    resumed = sweep_dir(tmp_path, "resumed", SPEC, range(2))  # chunks 0, 1 stored, then run
    assert sweep(tmp_path, "resumed", "--no-atlas") == 0
    assert (tmp_path / "out" / "results.parquet").read_bytes() == \
        (resumed / "results.parquet").read_bytes()
    assert not list((tmp_path / "out" / "chunks").iterdir())


def test_a_flush_stores_the_held_chunks_and_the_checkpoint_then_stores_each(
        tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    spec_sweep, raw = load_sweep(spec)
    d = SweepDir(tmp_path / "out", spec_sweep, raw, 3600.0)
    chunks = tmp_path / "out" / "chunks"
    try:
        d.store_chunk(2, compute_chunk(spec_sweep, 2))
        d.store_chunk(0, compute_chunk(spec_sweep, 0))
        assert not list(chunks.iterdir()) and d.held_points == 8
        d.flush()
        assert sorted(p.name for p in chunks.iterdir()) == ["part-00000.parquet",
                                                            "part-00002.parquet"]
        assert d.done_chunks() == {0, 2} and d.held_points == 0
        with pytest.raises(Exception, match="chunk 2 computed twice"):
            d.store_chunk(2, compute_chunk(spec_sweep, 2))
    finally:
        d.close()


@pytest.mark.parametrize("value", ["-1", "nan", "inf", "3601"])
def test_a_bad_checkpoint_is_one_line(value: str, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert sweep(tmp_path, "out", "--no-atlas", f"--checkpoint={value}") == 2
    assert "--checkpoint: must be >= 0 and at most 3600 s" in one_line(capsys)
    assert not (tmp_path / "out").exists()  # refused before DIR is touched


def test_a_failure_while_computing_stores_the_chunks_held(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A chunk that fails (here: the third) ends the sweep; the two done before it, held in
    memory, are stored first, so the same command resumes from them."""
    from crawler_ros.sweep import execute, run_sweep

    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    spec_sweep, raw = load_sweep(spec)

    def failing(sweep: object, k: int) -> dict:
        if k == 2:
            raise OSError("worker lost")
        return compute_chunk(spec_sweep, k)

    monkeypatch.setattr(execute, "compute_chunk", failing)
    d = SweepDir(tmp_path / "out", spec_sweep, raw, 3600.0)
    try:
        with pytest.raises(OSError, match="worker lost"):
            run_sweep(d, 1)
        assert d.held_points == 0 and d.done_chunks() == {0, 1}
    finally:
        d.close()


def test_a_stop_inside_a_flush_leaves_the_chunk_stored_once(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A stop signal just after a chunk file got its name (before the chunk left the held
    ones): the chunk counts as stored, and the next flush stores the rest, not it again."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    spec_sweep, raw = load_sweep(spec)
    d = SweepDir(tmp_path / "out", spec_sweep, raw, 3600.0)
    write = SweepDir._write_table
    calls: list[int] = []

    def stopped_after_the_first(self: SweepDir, chunk: int, table: object) -> None:
        write(self, chunk, table)
        calls.append(chunk)
        if len(calls) == 1:
            raise KeyboardInterrupt

    try:
        for k in (0, 1):
            d.store_chunk(k, compute_chunk(spec_sweep, k))
        monkeypatch.setattr(SweepDir, "_write_table", stopped_after_the_first)
        with pytest.raises(KeyboardInterrupt):
            d.flush()
        assert d.held_points == 4 and d.done_chunks() == {0}
        d.flush()
        assert calls == [0, 1] and d.held_points == 0 and d.done_chunks() == {0, 1}
    finally:
        d.close()
