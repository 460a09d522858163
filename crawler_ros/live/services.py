"""The simulator's services as Foxglove services: JSON requests, checked. No ROS import.

A Foxglove client calls ``/crawler_sim/pause`` with ``{"data": true}`` and gets
``{"success": true, "message": "paused"}`` back, as the ROS service answers. Requests are
hostile: bounded in size, strict JSON, exactly the fields of the ROS request.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

from foxglove import MessageSchema, Schema, Service, ServiceRequest, ServiceSchema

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


class ServiceCallError(Exception):
    """A service call that failed; its text is what the Foxglove client sees (the SDK sends
    an exception's text as the call's failure)."""


def request_fields(node: str, name: str, kind: ServiceKind, encoding: str,
                   payload: bytes) -> dict[str, bool]:
    """The checked fields of a call of ``node``'s service ``name``; ServiceCallError naming
    the service otherwise."""
    try:
        return parse_request(kind, encoding, payload)
    except RequestError as e:
        raise ServiceCallError(f"{node}/{name}: {e}") from None


def foxglove_service(full_name: str, kind: ServiceKind,
                     handler: Callable[[ServiceRequest], bytes]) -> Service:
    """The Foxglove service ``full_name`` of ``kind`` (JSON requests and responses, their
    JSON schemas advertised), answered by ``handler`` on the SDK's threads."""
    def schema(title: str, body: dict[str, object]) -> MessageSchema:
        return MessageSchema(encoding="json", schema=Schema(
            name=title, encoding="jsonschema", data=json.dumps(body).encode()))

    return Service(
        name=full_name,
        schema=ServiceSchema(name=kind.type_name,
                             request=schema(f"{kind.type_name}_Request", kind.request_schema),
                             response=schema(f"{kind.type_name}_Response",
                                             kind.response_schema)),
        handler=handler)
