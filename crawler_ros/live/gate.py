"""Foxglove clients of every generation on one port: a front for the SDK's server. No ROS.

foxglove-sdk 0.30 negotiates only its own subprotocol names (``foxglove.sdk.v1``, and
``foxglove.sdk.v1.1`` whose advertise carries a schema table) and answers HTTP 400 to a
client that offers only the older ``foxglove.websocket.v1``: Lichtblick before its PR #819,
PlotJuggler's Foxglove plugin, roslibjs-foxglove. Under the name ``foxglove.sdk.v1`` the SDK
speaks the protocol of ``foxglove.websocket.v1`` unchanged (Foxglove's stated position, and
what ``test_foxglove.py`` checks message by message against the v1 specification: server
info, advertise, message data, time, parameter values, services and their answers, status).

So the bridge's port is this front (``websockets``): it accepts either name, or both, picks
the newest offered the way the SDK does (``foxglove.sdk.v1.1`` > ``foxglove.sdk.v1`` >
``foxglove.websocket.v1``, whatever the client's order), opens one connection per client to
the SDK's server on 127.0.0.1 (``foxglove.sdk.v1`` for a legacy client, the client's own
name otherwise) and relays every message both ways unchanged: text stays text, bytes stay
bytes, nothing is parsed. What the SDK does per connection (subscriptions, its lossy queue
for a slow client, closing) stays per client; a close on either side closes the other with
its code.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Callable, Sequence
from http import HTTPStatus

from websockets.asyncio.client import ClientConnection, connect
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.http11 import Request, Response
from websockets.typing import Subprotocol

#: What foxglove-sdk 0.30 negotiates itself, newest first.
SDK_SUBPROTOCOLS = ("foxglove.sdk.v1.1", "foxglove.sdk.v1")
#: The name of the ws-protocol specification (v1), what older clients offer.
LEGACY_SUBPROTOCOL = "foxglove.websocket.v1"
#: Every name the front accepts, by preference.
SUBPROTOCOLS = (*SDK_SUBPROTOCOLS, LEGACY_SUBPROTOCOL)
#: Largest message a client may send (a request; parameter arrays are bounded far below).
MAX_CLIENT_MESSAGE = 1 << 20
#: Largest message the SDK's server may send through the front (a forwarded ROS message).
MAX_SERVER_MESSAGE = 64 << 20
#: Clients served at once (each is one more connection to the SDK's server).
MAX_CLIENTS = 32
#: Close codes that may be sent on (1005, 1006 and 1015 only describe a close).
_SENDABLE = frozenset({1000, 1001, 1002, 1003, 1007, 1008, 1009, 1010, 1011, 1012, 1013, 1014})

log = logging.getLogger("crawler_ros.live.gate")


def offered(headers: Headers) -> list[str]:
    """The subprotocol names a handshake request offers (every header, comma-separated)."""
    return [p.strip() for value in headers.get_all("Sec-WebSocket-Protocol")
            for p in value.split(",") if p.strip()]


def select(names: Sequence[str]) -> str | None:
    """The newest subprotocol of ours among ``names`` (the client's order does not matter,
    as in the SDK), or None."""
    for name in SUBPROTOCOLS:
        if name in names:
            return name
    return None


def upstream(name: str) -> str:
    """The name the front offers the SDK's server for a client that chose ``name``."""
    return name if name in SDK_SUBPROTOCOLS else "foxglove.sdk.v1"


def _close_code(connection: ServerConnection | ClientConnection) -> tuple[int, str]:
    code = connection.close_code
    if code in _SENDABLE or (code is not None and 3000 <= code <= 4999):
        return code, (connection.close_reason or "")[:120]
    return (1000, "") if code == 1005 else (1011, "the other side went away")


class Gate:
    """The front on ``host:port`` (0: any free port), relaying to the SDK's server whose
    port ``backend()`` says at each new connection (None while there is none).

    Runs its own asyncio loop in a daemon thread. Raises OSError if it cannot listen.
    """

    def __init__(self, host: str, port: int, backend: Callable[[], int | None]) -> None:
        self._backend = backend
        self._clients: set[ServerConnection] = set()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True,
                                        name="foxglove-gate")
        self._thread.start()
        try:
            self._server: Server = asyncio.run_coroutine_threadsafe(
                self._listen(host, port), self._loop).result(timeout=30)
        except BaseException:
            self._stop_loop()
            raise
        self.port = int(self._server.sockets[0].getsockname()[1])

    async def _listen(self, host: str, port: int) -> Server:
        return await serve(
            self._serve, host, port, subprotocols=[Subprotocol(s) for s in SUBPROTOCOLS],
            select_subprotocol=lambda _c, names: self._select(names),
            process_request=self._check, compression=None, server_header=None,
            max_size=MAX_CLIENT_MESSAGE, logger=log)

    @staticmethod
    def _select(names: Sequence[str]) -> Subprotocol | None:
        name = select(names)
        return Subprotocol(name) if name is not None else None

    def _check(self, connection: ServerConnection, request: Request) -> Response | None:
        """Refuse, as the SDK does, a client that offers none of our names; and any beyond
        MAX_CLIENTS."""
        if select(offered(request.headers)) is None:
            return connection.respond(HTTPStatus.BAD_REQUEST,
                                      "Missing expected sec-websocket-protocol header\n")
        if len(self._clients) >= MAX_CLIENTS:
            return connection.respond(HTTPStatus.SERVICE_UNAVAILABLE,
                                      f"more than {MAX_CLIENTS} clients\n")
        return None

    async def _serve(self, client: ServerConnection) -> None:
        port = self._backend()
        if port is None:
            await client.close(1013, "the server is restarting: connect again")
            return
        self._clients.add(client)
        try:
            async with connect(f"ws://127.0.0.1:{port}",
                               subprotocols=[Subprotocol(upstream(client.subprotocol or ""))],
                               compression=None, max_size=MAX_SERVER_MESSAGE, open_timeout=10,
                               ping_interval=None, user_agent_header=None) as server:
                await self._relay(client, server)
        except (OSError, InvalidHandshake, TimeoutError) as e:
            log.warning("the SDK's server did not take a client: %s", type(e).__name__)
            await client.close(1011, "the bridge's server is not available")
        finally:
            self._clients.discard(client)

    @staticmethod
    async def _relay(client: ServerConnection, server: ClientConnection) -> None:
        async def pump(src: ServerConnection | ClientConnection,
                       dst: ServerConnection | ClientConnection) -> None:
            try:
                async for message in src:
                    await dst.send(message)
            except ConnectionClosed:
                pass

        up = asyncio.ensure_future(pump(client, server))
        down = asyncio.ensure_future(pump(server, client))
        done, _pending = await asyncio.wait({up, down}, return_when=asyncio.FIRST_COMPLETED)
        first, other = (client, server) if up in done else (server, client)
        if first.close_code is None:  # the other side of ``first`` failed to take a message
            first, other = other, first
        code, reason = _close_code(first)
        await other.close(code, reason)
        await first.close(code, reason)
        for task in (up, down):
            task.cancel()
        await asyncio.gather(up, down, return_exceptions=True)

    @property
    def clients(self) -> int:
        """Clients connected now."""
        return len(self._clients)

    def close(self) -> None:
        """Stop listening and close every connection (bounded)."""
        async def stop() -> None:
            self._server.close()
            await self._server.wait_closed()

        if self._loop.is_running():
            try:
                asyncio.run_coroutine_threadsafe(stop(), self._loop).result(timeout=15)
            except (TimeoutError, RuntimeError):
                pass
        self._stop_loop()

    def _stop_loop(self) -> None:
        if self._loop.is_running():
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)
        if not self._loop.is_running():
            self._loop.close()
