"""The shipped Foxglove layout (``docs/foxglove-layout.json``), written here only.

The layout is the app's own exported form (``configById`` + the panel tree) so that
"Import from file..." loads it in the desktop and the web app. It names the channels as the
bridge serves them, which are also the topics of a recorded bag: the 3D panel shows the
bridge's scene live and the recorded ``markers`` of a bag; the plots and the regime read the
state topics, the same in both. ``python -m crawler_ros.live.layout > FILE`` writes it.
"""

from __future__ import annotations

import json
import sys

from .. import dialect
from .channels import FOLLOW_FRAME, SCENE_TOPIC, TRANSFORMS_TOPIC, resolve


def layout(ns: str = "/", sim: str = "crawler_sim", segments: int = 2) -> dict[str, object]:
    """The layout for a crawler of ``segments`` segments in namespace ``ns``."""
    legs, segs = resolve(ns, dialect.LEGS), resolve(ns, dialect.SEGMENTS)
    node = resolve(ns, sim)

    def series(topic: str, field: str, count: int, label: str) -> list[dict[str, object]]:
        return [{"value": f"{topic}.{field}[{i}]", "enabled": True,
                 "timestampMethod": "receiveTime", "label": f"{label}{i + 1}"}
                for i in range(count)]

    def plot(paths: list[dict[str, object]]) -> dict[str, object]:
        return {"paths": paths, "showXAxisLabels": True, "showYAxisLabels": True,
                "showLegend": True, "legendDisplay": "floating", "isSynced": True,
                "xAxisVal": "timestamp"}

    def service(name: str, payload: str, text: str) -> dict[str, object]:
        return {"serviceName": f"{node}/{name}", "requestPayload": payload,
                "layout": "horizontal", "buttonText": text, "timeoutSeconds": 10}

    config: dict[str, object] = {
        "3D!crawler": {
            "followTf": FOLLOW_FRAME, "followMode": "follow-position",
            "cameraState": {"distance": 8, "perspective": True, "phi": 50, "thetaOffset": 90,
                            "target": [0, 0, 0], "targetOffset": [0, -0.7, 0],
                            "targetOrientation": [0, 0, 0, 1], "fovy": 45, "near": 0.01,
                            "far": 5000},
            "scene": {}, "transforms": {},
            "topics": {resolve(ns, SCENE_TOPIC): {"visible": True},
                       resolve(ns, TRANSFORMS_TOPIC): {"visible": True},
                       resolve(ns, dialect.MARKERS): {"visible": True}},
            "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid",
                                "frameLocked": True, "size": 20, "divisions": 20,
                                "position": [0, 0, 0], "rotation": [0, 0, 0], "order": 1}},
        },
        "Plot!legs": plot(series(legs, "position", segments + 1, "leg ")),
        "Plot!tensions": plot(series(segs, "effort", segments, "T")),
        "StateTransitions!regime": {
            "paths": [{"value": f"{resolve(ns, dialect.REGIME)}.data",
                       "timestampMethod": "receiveTime", "label": "regime"}],
            "isSynced": True},
        "Parameters!sim": {"title": f"{node} parameters"},
        "CallService!pause": service("pause", '{"data": true}', "pause"),
        "CallService!resume": service("pause", '{"data": false}', "resume"),
        "CallService!step": service("step", "{}", "step"),
        "CallService!reset": service("reset", "{}", "reset"),
    }
    buttons = {"direction": "row",
               "first": {"direction": "row", "first": "CallService!pause",
                         "second": "CallService!resume"},
               "second": {"direction": "row", "first": "CallService!step",
                          "second": "CallService!reset"}}
    right = {"direction": "column", "splitPercentage": 60,
             "first": {"direction": "column", "first": "Plot!legs",
                       "second": {"direction": "column", "first": "Plot!tensions",
                                  "second": "StateTransitions!regime"}},
             "second": {"direction": "column", "splitPercentage": 25, "first": buttons,
                        "second": "Parameters!sim"}}
    return {"configById": config, "globalVariables": {}, "userNodes": {},
            "playbackConfig": {"speed": 1}, "layout": {
                "direction": "row", "splitPercentage": 50, "first": "3D!crawler",
                "second": right}}


def layout_text(ns: str = "/", sim: str = "crawler_sim", segments: int = 2) -> str:
    """The layout as the shipped file holds it."""
    return json.dumps(layout(ns, sim, segments), indent=2) + "\n"


if __name__ == "__main__":
    sys.stdout.write(layout_text())
