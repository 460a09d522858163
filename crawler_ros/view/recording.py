"""A recorded run as a Rerun recording: the bag read with the project's reader, logged
through ``entities``. No ROS import.

The states come from ``analysis.load_run`` (one time base: the simulation's; each regime
text takes the stamp of its tick), and so do the slip events of ``state/events`` (their exact
times), all read with the topic dialect and the topics' types checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr

from .. import dialect, outputs
from ..analysis import Run, load_run
from ..bag import BagError
from ..model import CrawlerParams
from .entities import RecordingLogger, blueprint

APP_ID = "crawler_ros"


@dataclass
class Recorded:
    """What the viewer shows of one bag: the crawler's states and its events."""

    run: Run
    events: list[dialect.EventRecord] = field(default_factory=list)

    @property
    def params(self) -> CrawlerParams | None:
        """The recorded model (``state/model``; the paper's defaults without one, as in
        ``crawler-ros plot``), or None if its N is not that of the recorded states."""
        params = self.run.params
        n = len(self.run.legs[0][1]) - 1 if self.run.legs else None
        return params if params.segments == n else None


def read_bag(path: Path, namespace: str | None = None) -> Recorded:
    """The crawler of a bag (``namespace``, or its only one); BagError / DialectError if it
    is unusable or holds no ``state/legs`` message."""
    run = load_run(path, namespace)
    if not run.legs:
        raise BagError(f"{path}: no state/legs messages of the crawler "
                       f"{run.namespace or '/'}; nothing to show")
    return Recorded(run, sorted(run.events, key=lambda e: e.stamp_ns))


def recording_id(path: Path, namespace: str) -> str:
    """The recording's id: the bag and crawler it shows (what the viewer names it by)."""
    return f"{Path(path).name}{namespace or ''}"


def log_recorded(rec: rr.RecordingStream, recorded: Recorded) -> None:
    """Every state and event of ``recorded`` into ``rec`` (whole columns at once)."""
    run = recorded.run
    log = RecordingLogger(rec)
    if recorded.params is not None:
        log.model(recorded.params)
    log.legs([r[0] for r in run.legs], [r[1] for r in run.legs])
    log.segments([r[0] for r in run.segments], [r[1] for r in run.segments],
                 [r[3] for r in run.segments])
    log.regime([s for s, _c in run.regime], [c for _s, c in run.regime])
    log.events(recorded.events)


def new_stream(rid: str) -> rr.RecordingStream:
    """A recording stream of this project (no wall-clock timelines: only ``sim_time``)."""
    rec = rr.RecordingStream(APP_ID, recording_id=rid, send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    return rec


def save_rrd(recorded: Recorded, path: Path, rid: str) -> None:
    """Write the recording, with its blueprint, to the new file ``path`` (the caller makes
    it a temporary name and renames it)."""
    rec = new_stream(rid)
    rec.save(path, default_blueprint=blueprint(recorded.params))
    log_recorded(rec, recorded)
    rec.flush()
    rec.disconnect()


def check_output(path: Path, force: bool) -> None:
    """Refuse ``path`` up front if it is not an ``.rrd`` name, a directory, or exists
    (without ``force``)."""
    outputs.check(path, (".rrd",), force, "Rerun recording")


def write_rrd(recorded: Recorded, path: Path, rid: str, force: bool = False) -> None:
    """``save_rrd`` put in place the way every output is (``crawler_ros.outputs``)."""
    check_output(path, force)
    outputs.write_new(path, lambda tmp: save_rrd(recorded, tmp, rid), force)
