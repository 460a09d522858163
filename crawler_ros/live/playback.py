"""Foxglove's playback bar in front of ``crawler_replay``. No ROS import.

The replay says where it is on its latched ``~/progress`` (``bag.player.Progress``); the
bridge serves Foxglove's ``playbackControl`` with that bag's time range, shows the replay's
state as Foxglove's ``PlaybackState`` and turns the app's requests (play, pause, a speed, a
seek) into the replay's controls: ``Plan`` says which; the bridge sends a pause before the seek
(so the replay stands exactly at the seek time) and a resume after it, once the replay has
confirmed the seek (Foxglove sends "seek to the start, then play" to loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from foxglove.websocket import PlaybackCommand, PlaybackState, PlaybackStatus

from ..bag.player import ENDED, PAUSED, PLAYING, PlayerError, Progress, check_rate

STATUS = {PLAYING: PlaybackStatus.Playing, PAUSED: PlaybackStatus.Paused,
          ENDED: PlaybackStatus.Ended}


@dataclass(frozen=True)
class Plan:
    """What one playback request asks of the replay, checked: a seek (bag ns, clamped into
    the bag), a new rate, then play or pause; ``refused`` says what was not taken."""

    seek_ns: int | None
    rate: float | None
    play: bool
    refused: str = ""


def plan(command: PlaybackCommand, speed: float, seek_ns: int | None,
         progress: Progress) -> Plan:
    """The plan of a request (``PlaybackControlRequest``'s fields) for the replay at
    ``progress``."""
    refused = ""
    rate: float | None = None
    try:
        wanted = check_rate(float(speed))
        if not math.isclose(wanted, progress.rate, rel_tol=1e-6):
            rate = wanted
    except (PlayerError, TypeError, ValueError) as e:
        refused = f"speed not taken: {e}"
    seek = None
    if seek_ns is not None:
        seek = min(progress.end_ns, max(progress.start_ns, int(seek_ns)))
    return Plan(seek, rate, command == PlaybackCommand.Play, refused)


@dataclass(frozen=True)
class Change:
    """What a new progress message changes for the clients."""

    restart: bool  # another bag (time range): the server starts again with its range
    seeked: bool  # a seek or a new loop: the time jumped
    state: bool  # state or rate changed


class PlaybackView:
    """The replay as the bridge last heard it (None until its first progress)."""

    def __init__(self) -> None:
        self.progress: Progress | None = None
        #: the time range the server was started with (None: no playback control)
        self.served: tuple[int, int] | None = None

    def update(self, progress: Progress) -> Change:
        """A progress message, already parsed."""
        before, self.progress = self.progress, progress
        span = (progress.start_ns, progress.end_ns)
        if before is None:
            return Change(restart=span != self.served, seeked=False, state=True)
        return Change(restart=span != self.served,
                      seeked=progress.generation != before.generation,
                      state=(progress.state, progress.rate) != (before.state, before.rate))

    @property
    def time_range(self) -> tuple[int, int] | None:
        """The bag's (first, last) log time, once heard."""
        p = self.progress
        return (p.start_ns, p.end_ns) if p is not None else None

    def state(self, did_seek: bool = False, plan: Plan | None = None) -> PlaybackState | None:
        """Foxglove's PlaybackState: the replay's, or what ``plan`` will make of it."""
        p = self.progress
        if p is None:
            return None
        status = STATUS[p.state]
        time_ns, rate = p.time_ns, p.rate
        if plan is not None:
            if plan.seek_ns is not None:
                time_ns = plan.seek_ns
            if plan.rate is not None:
                rate = plan.rate
            if plan.seek_ns is not None or p.state != ENDED:
                status = PlaybackStatus.Playing if plan.play else PlaybackStatus.Paused
        return PlaybackState(status=status, current_time=time_ns, playback_speed=rate,
                             did_seek=did_seek, request_id=None)
