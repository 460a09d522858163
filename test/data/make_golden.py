"""Write ``golden/``: a small bag of a 2-segment run, written by rosbags (not our writer).

Run once (``python test/data/make_golden.py``); the bag is checked in and the tests read it
as a fixed file. The states come from the exact solver, ticks of 10 ms, 40 published states.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from crawler_ros import dialect, timebase
from crawler_ros.model import Crawler, CrawlerParams

TS = get_typestore(Stores.ROS2_JAZZY)
OUT = Path(__file__).parent / "golden"


def main() -> None:
    params = {"stiffness": [1.0, 1.0], "rest_length": [1.0, 1.0], "friction_forward": [1.0],
              "friction_backward": [1.5]}
    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    if OUT.exists():
        shutil.rmtree(OUT)
    js, hdr, tm = (TS.types[t] for t in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                          "builtin_interfaces/msg/Time"))
    string = TS.types["std_msgs/msg/String"]

    def ser(msg: object, t: str) -> bytes:
        return bytes(TS.serialize_cdr(msg, t))

    with Writer(OUT, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = {name: w.add_connection(f"/state/{name}", t, typestore=TS) for name, t in (
            ("legs", "sensor_msgs/msg/JointState"), ("segments", "sensor_msgs/msg/JointState"),
            ("regime", "std_msgs/msg/String"), ("events", "std_msgs/msg/String"),
            ("model", "std_msgs/msg/String"))}
        log = 1_700_000_000_000_000_000  # receive times: wall clock, another time base
        w.write(c["model"], log, ser(string(data=dialect.model_text(params)),
                                     "std_msgs/msg/String"))
        rate = (0.0, 0.0)
        for k in range(40):
            stamp = k * 10_000_000
            if k:
                rate = (0.0, -40.0) if k < 15 else (40.0, 0.0) if k < 28 else (-40.0, 40.0)
                before = len(crawler.events)
                crawler.advance(rate, 0.01)
                for e in list(crawler.events)[before:]:
                    ns = round(e.time * 1e9)  # the event's exact time, in the run's time
                    w.write(c["events"], log + stamp, ser(string(data=dialect.event_text(
                        ns, e.leg, e.before.char, e.after.char)), "std_msgs/msg/String"))
            sec, nsec = timebase.split_ns(stamp)
            h = hdr(stamp=tm(sec=sec, nanosec=nsec), frame_id="world")
            legs = list(crawler.legs)
            w.write(c["legs"], log + stamp + 1000, ser(js(
                header=h, name=dialect.leg_names(2), position=np.array(legs),
                velocity=np.zeros(3), effort=np.zeros(3)), "sensor_msgs/msg/JointState"))
            w.write(c["segments"], log + stamp + 2000, ser(js(
                header=h, name=dialect.segment_names(2), position=np.array(crawler.eps),
                velocity=np.array(rate), effort=np.array(crawler.tension)),
                "sensor_msgs/msg/JointState"))
            w.write(c["regime"], log + stamp + 3000, ser(string(data=dialect.regime_text(
                crawler.regime.code)), "std_msgs/msg/String"))
    print(f"wrote {OUT}: {sum(p.stat().st_size for p in OUT.iterdir())} bytes, "
          f"{len(crawler.events)} events")


if __name__ == "__main__":
    main()
