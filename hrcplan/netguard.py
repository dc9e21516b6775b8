"""The console's edge on the network: who may connect, how many, for how long.

- **Names.** The console answers only requests whose ``Host`` is one of this
  machine's own names or addresses (its host name, its fully qualified name,
  what they resolve to, the address it listens on, loopback) or a name the
  operator allowed (``--allow-host``), whatever address it listens on: a page
  of another site cannot rebind its own name to the console's address and
  read or drive the run (DNS rebinding). A WebSocket's ``Origin``, if it has
  one, must be the page the console served: the same host and port as its
  ``Host``, and an allowed name.
- **Connections.** At most MAX_CONNECTIONS at once (and half the process's
  file descriptors, so that accepting never fails): one more closes the
  oldest that has not sent its request yet (or, if all have, itself). A
  request must arrive whole within REQUEST_S seconds of the connection opening
  (or of the previous response), and its response be taken within RESPONSE_S;
  a connection the server closes is gone within CLOSE_S, whether or not its
  peer reads what was left to send. Connections that send nothing, trickle,
  or never read cannot hold the console.
- **Errors** of the server (a refused connection, a request that is not HTTP,
  an accept that fails) are told once each, never as tracebacks.
"""

from __future__ import annotations

import asyncio
import errno
import logging
import resource
import socket
from collections.abc import Callable, Iterable
from contextlib import suppress
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar
from urllib.parse import urlsplit

from hrcplan.errors import WorldError
from hrcplan.reading import cut

if TYPE_CHECKING:
    import h11

MAX_CONNECTIONS = 64
"""Connections at once: a console has a few tabs and a bridge, each with one WebSocket."""
REQUEST_S = 10.0
"""Seconds a connection has to send a whole request (head and body)."""
RESPONSE_S = 30.0
"""Seconds a connection has to take a whole response (the console's are at most a few
MiB, sent at once)."""
CLOSE_S = 15.0
"""Seconds a connection the server closed may take to be gone: more than the 10 s a
WebSocket's closing handshake takes at most, then it is cut (a peer that never reads
would otherwise keep it open, and count against MAX_CONNECTIONS, for ever)."""
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def own_names(bind: str, allowed: Iterable[str] = ()) -> frozenset[str]:
    """The names and addresses the console answers to, listening on ``bind``, with the
    names ``allowed`` besides."""
    # The address listened on itself too, 0.0.0.0 included: it is the URL printed.
    names = {*LOOPBACK, *allowed, bind}
    for name in {socket.gethostname(), socket.getfqdn()}:
        names.add(name)
        with suppress(OSError, UnicodeError):
            names.update(str(info[4][0]) for info in socket.getaddrinfo(name, None))
    return frozenset(n.lower().rstrip(".") for n in names if n)


def host_of(value: str) -> str | None:
    """The host a ``Host`` header (or an origin's ``host:port``) names, lowercase, without
    its port; None if it is not one."""
    value = value.strip().lower()
    if value.startswith("["):  # an IPv6 address, [::1]:8765
        name, bracket, rest = value[1:].partition("]")
        if not bracket or (rest and not (rest[:1] == ":" and rest[1:].isdigit())):
            return None
        return name
    name, colon, port = value.partition(":")
    if colon and not port.isdigit():
        return None
    return name.rstrip(".") or None


def refusal(headers: list[tuple[bytes, bytes]], names: frozenset[str],
            websocket: bool) -> str | None:
    """Why a request with ``headers`` is not answered (None: it is)."""
    hosts = [v.decode("latin-1") for k, v in headers if k == b"host"]
    if len(hosts) != 1:
        return "a request needs one Host header"
    host = host_of(hosts[0])
    if host is None or host not in names:
        shown = cut(hosts[0])
        return (f"this console does not answer to the name {shown}; if that is a name of "
                "this machine, start it with --allow-host NAME")
    origins = [v.decode("latin-1") for k, v in headers if k == b"origin"]
    if websocket and origins:
        origin = urlsplit(origins[0])
        if len(origins) > 1 or origin.scheme not in ("http", "https") or \
                origin.netloc.lower() != hosts[0].strip().lower():
            return "another site's page may not connect"
    return None


class HostCheck:
    """ASGI middleware: requests (HTTP and WebSocket) to a name the console does not
    answer to are refused (400; a WebSocket is closed before it opens)."""

    def __init__(self, app: Any, names: frozenset[str]) -> None:
        self.app, self.names = app, names

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket"):
            why = refusal(scope["headers"], self.names, scope["type"] == "websocket")
            if why is not None:
                await _refuse(scope, receive, send, why)
                return
        await self.app(scope, receive, send)


async def _refuse(scope: Any, receive: Any, send: Any, why: str) -> None:
    from starlette.responses import PlainTextResponse
    from starlette.websockets import WebSocket

    if scope["type"] == "websocket":
        await WebSocket(scope, receive, send).close(code=1008, reason=why[:120])
    else:
        await PlainTextResponse(why, status_code=400)(scope, receive, send)


def guarded_http() -> type[asyncio.Protocol]:
    """uvicorn's HTTP/1.1 protocol with the console's bounds on connections and time."""
    from uvicorn.protocols.http.h11_impl import H11Protocol

    limit = _connection_limit()

    class Guarded(_Clocked, H11Protocol):
        """At most MAX_CONNECTIONS at once; a request in within REQUEST_S seconds, its
        response taken within RESPONSE_S; closed means gone within CLOSE_S."""

        slow: ClassVar[dict[_Clocked, None]] = {}

        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            _cut_when_closed(transport, self.loop)
            if len(self.connections) > limit and \
                    not _make_room(self.slow, transport, self.logger):
                return
            self.watch()

        def data_received(self, data: bytes) -> None:
            super().data_received(data)
            self.watch()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            self.watch()

        def connection_lost(self, exc: Exception | None) -> None:
            self.stop_clock()
            super().connection_lost(exc)

        def handle_websocket_upgrade(self, event: h11.Request) -> None:
            self.upgraded = True
            self.stop_clock()
            super().handle_websocket_upgrade(event)

    return Guarded


class _Clocked:
    """An HTTP connection's one clock: for its request to come in whole (REQUEST_S), or
    for its response to be taken (RESPONSE_S); ``slow`` holds the connections waiting
    for a request, oldest first (one registry a server)."""

    loop: asyncio.AbstractEventLoop
    transport: asyncio.Transport
    conn: h11.Connection
    slow: ClassVar[dict[_Clocked, None]]
    timer: asyncio.TimerHandle | None = None
    waits_for: str | None = None  # what the timer runs for: "request", "response"
    upgraded = False  # a WebSocket now: its own protocol has the connection

    def watch(self) -> None:
        """Run the clock for a request that has not come in whole, or for a response
        not taken yet; stop it otherwise."""
        waits_for = None if self.upgraded or self.transport.is_closing() else \
            _awaited(self.conn)
        if waits_for != self.waits_for:
            self.stop_clock()
            self.waits_for = waits_for
            if waits_for == "request":
                self.timer = self.loop.call_later(REQUEST_S, self.too_slow)
                self.slow[self] = None
            elif waits_for == "response":
                self.timer = self.loop.call_later(RESPONSE_S, self.transport.abort)

    def stop_clock(self) -> None:
        self.waits_for = None
        if self.timer is not None:
            self.timer.cancel()
            self.timer = None
        self.slow.pop(self, None)

    def too_slow(self) -> None:
        self.timer = None
        self.slow.pop(self, None)
        if _awaited(self.conn) == "request" and not self.transport.is_closing():
            self.transport.close()


def _connection_limit() -> int:
    """Connections at once: MAX_CONNECTIONS, and below the process's file descriptors too,
    so that an accept never fails for want of one."""
    descriptors = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    spare = descriptors // 2 if descriptors != resource.RLIM_INFINITY else MAX_CONNECTIONS
    return min(MAX_CONNECTIONS, spare)


def _make_room(slow: dict[_Clocked, None], transport: asyncio.Transport,
               logger: logging.Logger) -> bool:
    """One connection too many (``transport``'s): the oldest connection still waiting for
    its request (``slow``, oldest first) makes room, so that holding idle connections
    cannot lock the console out; if there is none, the new one is closed. Whether the
    new one stays."""
    oldest = next(iter(slow), None)
    logger.warning("more than %d connections at once: the oldest that has not sent its "
                   "request is closed", MAX_CONNECTIONS)
    if oldest is None:
        transport.abort()
        return False
    slow.pop(oldest)
    oldest.transport.abort()
    return True


def _awaited(conn: h11.Connection) -> str | None:
    """What an HTTP connection's clock runs for: "request", its client's request is not in
    whole yet; "response", its response is not out yet; None: neither."""
    import h11

    if conn.their_state in (h11.IDLE, h11.SEND_BODY):
        return "request"
    if conn.our_state in (h11.SEND_RESPONSE, h11.SEND_BODY):
        return "response"
    return None


def _cut_when_closed(transport: asyncio.Transport, loop: asyncio.AbstractEventLoop) -> None:
    """Make ``transport``'s close cut the connection if it has not ended CLOSE_S later.

    asyncio's close waits until the peer has read what is left to send; uvicorn closes
    that way after a keep-alive wait, a WebSocket's ping timeout or its end, so a peer
    that never reads would hold its connection for ever. Aborting an ended transport
    does nothing.
    """
    close = transport.close

    def close_then_cut() -> None:
        close()
        loop.call_later(CLOSE_S, transport.abort)

    transport.close = close_then_cut  # type: ignore[method-assign]


class Once(logging.Filter):
    """Each message of a logger once: a flood of bad connections is one line each kind."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        key = str(record.msg)
        if key in self.seen:
            return False
        self.seen.add(key)
        record.exc_info = record.exc_text = None  # the line, not a traceback
        return True


def loop_errors(note: Callable[[str], None]) -> Callable[[asyncio.AbstractEventLoop,
                                                            dict[str, Any]], None]:
    """An event loop's exception handler that tells ``note`` each kind of error once
    (an accept that fails for want of file descriptors repeats every second)."""
    seen: set[str] = set()

    def handle(loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        error = context.get("exception")
        what = str(context.get("message", "an error"))
        key = f"{what} {type(error).__name__}"
        if key not in seen:
            seen.add(key)
            note(f"hrcplan serve: {what}" + (f": {error}" if error is not None else "")
                 + " (said once)")

    return handle


@dataclass(frozen=True)
class Address:
    host: str = "127.0.0.1"
    port: int = 8765

    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"


def bind(address: Address) -> socket.socket:
    """The listening socket (port 0: any free port); WorldError if it cannot be had."""
    family = socket.AF_INET6 if ":" in address.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((address.host, address.port))
        sock.listen(128)
    except OSError as e:
        sock.close()
        advice = {
            errno.EADDRINUSE: "something else listens there: choose another --port (0: any "
                              "free one) or stop it",
            errno.EADDRNOTAVAIL: "that is not an address of this machine: give one of its "
                                 "own (127.0.0.1, the default; 0.0.0.0 for all)",
            errno.EACCES: "ports below 1024 need more rights: choose a --port from 1024 on",
        }.get(e.errno or 0, "check --host and --port")
        what = e.strerror or str(e)
        if isinstance(e, socket.gaierror):
            advice = "no such host name: give an address of this machine, e.g. 127.0.0.1"
        raise WorldError(f"--host {address.host} --port {address.port}: cannot listen there "
                         f"({what}); {advice}") from None
    return sock
