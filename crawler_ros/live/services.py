"""The simulator's services as Foxglove services: JSON requests, checked. No ROS import.

A Foxglove client calls ``/crawler_sim/pause`` with ``{"data": true}`` and gets
``{"success": true, "message": "paused"}`` back, as the ROS service answers. Requests are
hostile: bounded in size, strict JSON, exactly the fields of the ROS request.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

#: Longest request payload accepted (a Trigger request is ``{}``).
MAX_PAYLOAD = 4096

_RESPONSE_SCHEMA = {"type": "object", "properties": {
    "success": {"type": "boolean"}, "message": {"type": "string"}}}


class RequestError(ValueError):
    """A service request that is not acceptable (one line)."""


@dataclass(frozen=True)
class ServiceKind:
    """A ROS service type the bridge forwards: its name and its request's bool fields."""

    type_name: str
    fields: tuple[str, ...]

    @property
    def request_schema(self) -> dict[str, object]:
        """JSON schema of the request."""
        return {"type": "object", "properties": {f: {"type": "boolean"} for f in self.fields},
                "required": list(self.fields), "additionalProperties": False}

    @property
    def response_schema(self) -> dict[str, object]:
        """JSON schema of the response (Trigger and SetBool answer alike)."""
        return dict(_RESPONSE_SCHEMA)


TRIGGER = ServiceKind("std_srvs/srv/Trigger", ())
SET_BOOL = ServiceKind("std_srvs/srv/SetBool", ("data",))

#: The simulator's services, relative to its node name (``~/reset``): name -> kind.
SIM_SERVICES = {"reset": TRIGGER, "pause": SET_BOOL, "step": TRIGGER}


def parse_request(kind: ServiceKind, encoding: str, payload: bytes) -> dict[str, bool]:
    """The fields of a request, checked; RequestError saying why not.

    An empty payload is an empty request (the Foxglove Service Call panel may send one).
    """
    if encoding != "json":
        raise RequestError(f"unsupported encoding {encoding[:20]!r} (use json)")
    if len(payload) > MAX_PAYLOAD:
        raise RequestError(f"request longer than {MAX_PAYLOAD} bytes")
    data: object = {}
    if payload.strip():
        def no_constant(name: str) -> object:
            raise RequestError(f"{name} is not allowed")

        try:
            data = json.loads(payload.decode("utf-8"), parse_constant=no_constant)
        except (UnicodeDecodeError, ValueError, RecursionError) as e:
            if isinstance(e, RequestError):
                raise
            raise RequestError(f"not valid JSON ({str(e).splitlines()[0][:80]})") from None
    if not isinstance(data, dict):
        raise RequestError(f"expected a JSON object, got {type(data).__name__}")
    extra = sorted(set(data) - set(kind.fields))
    if extra:
        raise RequestError(f"{kind.type_name} has no field {str(extra[0])[:40]!r}")
    out = {}
    for f in kind.fields:
        if not isinstance(data.get(f), bool):
            raise RequestError(f"{kind.type_name}: field {f!r} must be true or false")
        out[f] = data[f]
    return out


def response_payload(success: bool, message: str) -> bytes:
    """The JSON answer of a Trigger or SetBool call."""
    return json.dumps({"success": bool(success), "message": str(message)}).encode()
