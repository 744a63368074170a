"""The review server's request checks, in one place: every request and every API endpoint pass them.

`serve_folder` serves a page folder and a table of API endpoints
(:class:`Endpoint`) on 127.0.0.1. Each request is checked before anything
else runs:

* ``Host`` must be ``127.0.0.1``, ``localhost`` or ``[::1]`` with the
  server's port, or a name given with ``--host`` (403 otherwise): a web page
  the user visits cannot reach the server by DNS rebinding;
* static files are served only from inside the folder: a path with a NUL
  byte, a ``..`` or bad UTF-8 is refused (400/404), a symlink that leads
  outside the folder is not followed (404), and folders are never listed;
* an API call with a foreign ``Origin`` or ``Sec-Fetch-Site: cross-site``
  is refused (403); a ``POST`` must say ``Content-Type: application/json``
  (415, so a browser cannot send it without asking first), give a
  ``Content-Length`` of at most `MAX_REQUEST_BYTES` (411/400/413), and its
  body must arrive within `REQUEST_TIMEOUT` seconds (408) and be one UTF-8
  JSON object nested at most `MAX_REQUEST_JSON_DEPTH` deep, without ``NaN``
  or ``Infinity`` (400).

An endpoint gets the request's JSON object (``{}`` for a ``GET``) and returns
what is sent back as JSON; a `SakugaError` it raises is answered 400 with
``{"error": MESSAGE}``. Nothing a client sends prints a traceback.
"""

from __future__ import annotations

import email.utils
import os
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from http import HTTPStatus
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import unquote_to_bytes, urlsplit

from ..errors import OutputError, SakugaError
from ..names import is_inside
from ..jsondoc import parse_json
from ..limits import MAX_REQUEST_BYTES, MAX_REQUEST_JSON_DEPTH, REQUEST_TIMEOUT

__all__ = ["Endpoint", "RequestRefused", "allowed_hosts", "check_host_name", "make_server",
           "read_json_object", "serve_folder"]

#: The names the server answers to without ``--host`` (the loopback addresses).
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
_HOST_RE = re.compile(r"(?:[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
                      r"(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*"
                      r"|\[[0-9A-Fa-f:.]+\])(?::[0-9]{1,5})?")
_LENGTH_RE = re.compile(r"[0-9]{1,20}")


class RequestRefused(Exception):
    """A request the server answers with ``status`` and ``{"error": message}``."""

    def __init__(self, status: HTTPStatus, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class Endpoint:
    """One API endpoint: its method (``GET`` or ``POST``) and its handler."""

    method: str
    handle: Callable[[dict[str, Any]], Any]


def check_host_name(value: str, flag: str = "--host") -> str:
    """``value`` if it is a host name or ``[IPv6]``, optionally with ``:port``; else `OutputError`."""
    if not _HOST_RE.fullmatch(value):
        raise OutputError(f"{flag} {value!r}: expected a host name such as 'studio-pc' or "
                          "'studio-pc:9000' (letters, digits, '-', '.'; [IPv6] in brackets)")
    return value


def allowed_hosts(port: int, extra: Iterable[str] = ()) -> frozenset[str]:
    """The ``Host`` values the server on ``port`` accepts (lower case): each loopback name
    and each of ``extra`` with the port (``extra`` names that give a port keep theirs)."""
    out = set()
    for name in (*LOOPBACK_NAMES, *extra):
        name = name.lower()
        if re.search(r":[0-9]+$", name) and not name.endswith("]"):
            out.add(name)
            continue
        out.add(f"{name}:{port}")
        if port == 80:
            out.add(name)
    return frozenset(out)


def _depth(doc: Any) -> int:
    """How deeply ``doc`` nests lists and objects (a scalar: 0), without recursion."""
    deepest = 0
    stack = [(doc, 1)]
    while stack:
        value, d = stack.pop()
        if isinstance(value, dict):
            value = list(value.values())
        elif not isinstance(value, list):
            continue
        deepest = max(deepest, d)
        if d > MAX_REQUEST_JSON_DEPTH:
            break
        stack.extend((v, d + 1) for v in value)
    return deepest


def read_json_object(headers: Any, rfile: Any, timeout: float = REQUEST_TIMEOUT) -> dict[str, Any]:
    """The JSON object of a request body, after every check of the module docstring
    (``timeout``: the seconds ``rfile`` waits, for the message)."""
    if headers.get("Transfer-Encoding") is not None:
        raise RequestRefused(HTTPStatus.LENGTH_REQUIRED,
                             "a chunked body is not accepted; send Content-Length")
    lengths = headers.get_all("Content-Length") or []
    if not lengths:
        raise RequestRefused(HTTPStatus.LENGTH_REQUIRED, "no Content-Length; send the body's "
                             "length in bytes")
    if len(set(lengths)) > 1:
        raise RequestRefused(HTTPStatus.BAD_REQUEST, "two different Content-Length headers; "
                             "send one")
    text = lengths[0].strip()
    if not _LENGTH_RE.fullmatch(text):
        shown = text if len(text) <= 40 else text[:37] + "..."
        raise RequestRefused(HTTPStatus.BAD_REQUEST, f"Content-Length {shown!r} is not a byte "
                             "count; send the body's length in bytes")
    n = int(text)
    if n > MAX_REQUEST_BYTES:
        raise RequestRefused(HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                             f"Content-Length {n} is over the limit of {MAX_REQUEST_BYTES} "
                             "bytes of a request body")
    try:
        body = rfile.read(n)
    except TimeoutError:
        raise RequestRefused(HTTPStatus.REQUEST_TIMEOUT, f"the body did not arrive within "
                             f"{timeout:g} s") from None
    if len(body) < n:
        raise RequestRefused(HTTPStatus.BAD_REQUEST, f"the body ended after {len(body)} of its "
                             f"{n} bytes")
    if not body.strip():
        return {}
    try:
        source = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RequestRefused(HTTPStatus.BAD_REQUEST, f"the request body is not UTF-8 (byte "
                             f"{exc.start}); send UTF-8 JSON") from None
    try:
        doc = parse_json(source, constants=False)
    except SakugaError as exc:
        raise RequestRefused(HTTPStatus.BAD_REQUEST, f"the request body: {exc}") from None
    if _depth(doc) > MAX_REQUEST_JSON_DEPTH:
        raise RequestRefused(HTTPStatus.BAD_REQUEST, f"the request body is nested more than "
                             f"{MAX_REQUEST_JSON_DEPTH} deep; send a flat JSON object")
    if not isinstance(doc, dict):
        raise RequestRefused(HTTPStatus.BAD_REQUEST, "expected a JSON object of settings")
    return doc


def _static_path(folder: str, url_path: str) -> str:
    """The real file of ``url_path`` inside ``folder`` (itself a real path), or `RequestRefused`."""
    raw = unquote_to_bytes(url_path)
    try:
        path = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RequestRefused(HTTPStatus.BAD_REQUEST, "the path is not UTF-8") from None
    if "\x00" in path or "\\" in path or not path.isprintable():
        raise RequestRefused(HTTPStatus.BAD_REQUEST, "the path holds a control character or "
                             "a backslash")
    parts = [p for p in path.split("/") if p not in ("", ".")]
    if ".." in parts:
        raise RequestRefused(HTTPStatus.NOT_FOUND, "no such file")
    real = os.path.realpath(os.path.join(folder, *parts))
    if not is_inside(real, folder):
        raise RequestRefused(HTTPStatus.NOT_FOUND, "no such file")  # a symlink out of the folder
    if os.path.isdir(real):
        index = os.path.realpath(os.path.join(real, "index.html"))
        if not (path.endswith("/") and os.path.isfile(index) and is_inside(index, folder)):
            raise RequestRefused(HTTPStatus.NOT_FOUND, "folders are not listed")
        return index
    if not os.path.isfile(real):
        raise RequestRefused(HTTPStatus.NOT_FOUND, "no such file")
    return real


def _handler_class(folder: Path, endpoints: Mapping[str, Endpoint], hosts: frozenset[str],
                   quiet: bool) -> type[SimpleHTTPRequestHandler]:
    root = os.path.realpath(folder)
    origins = frozenset(f"http://{h}" for h in hosts)

    class Handler(SimpleHTTPRequestHandler):
        timeout = REQUEST_TIMEOUT
        # keep-alive: the page's next re-plan goes out on an open connection to a thread
        # waiting for it (HTTP/1.0 opened a connection and started a thread per request);
        # each answer leaves in one write (the headers buffered with the body) and at once
        # (no Nagle delay waiting for the browser's ACK of the previous write)
        protocol_version = "HTTP/1.1"
        disable_nagle_algorithm = True
        wbufsize = 1 << 16

        def __init__(self, *a, **kw):
            super().__init__(*a, directory=root, **kw)

        def log_message(self, format, *args):  # noqa: A002 - the stdlib's signature
            if not quiet:
                super().log_message(format, *args)

        def end_headers(self):
            self.send_header("Cache-Control", "no-cache")
            self.send_header("X-Content-Type-Options", "nosniff")
            super().end_headers()

        def _json(self, status: int, doc: Any) -> None:
            import json

            body = json.dumps(doc, separators=(",", ":")).encode()
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def _refuse(self, exc: RequestRefused) -> None:
            self.close_connection = True
            self.log_message("refused %s %s: %d %s", self.command, self.path[:200],
                             int(exc.status), exc.message)
            self._json(exc.status, {"error": exc.message})

        def _check_host(self) -> None:
            host = (self.headers.get("Host") or "").strip().lower()
            if host not in hosts:
                raise RequestRefused(HTTPStatus.FORBIDDEN, f"Host {host[:100]!r} is not this "
                                     "server's; open the URL it printed (or give --host NAME)")

        def _check_api(self, endpoint: Endpoint) -> dict[str, Any]:
            if self.command not in (endpoint.method, "HEAD" if endpoint.method == "GET" else ""):
                raise RequestRefused(HTTPStatus.METHOD_NOT_ALLOWED,
                                     f"{self.command} is not allowed here; use {endpoint.method}")
            origin = self.headers.get("Origin")
            if origin is not None and origin.strip().lower() not in origins:
                raise RequestRefused(HTTPStatus.FORBIDDEN, f"a request from {origin[:100]!r} "
                                     "(another site) is not accepted")
            if (self.headers.get("Sec-Fetch-Site") or "").strip().lower() == "cross-site":
                raise RequestRefused(HTTPStatus.FORBIDDEN, "a cross-site request is not accepted")
            if endpoint.method != "POST":
                return {}
            ctype = (self.headers.get("Content-Type") or "").lower().split(";")
            params = {p.strip() for p in ctype[1:] if p.strip()}
            if ctype[0].strip() != "application/json" or not params <= {"charset=utf-8"}:
                raise RequestRefused(HTTPStatus.UNSUPPORTED_MEDIA_TYPE,
                                     "send the body as Content-Type: application/json")
            return read_json_object(self.headers, self.rfile, self.timeout)

        def _route(self) -> None:
            if self.command != "POST" and (self.headers.get("Transfer-Encoding") is not None
                                           or (self.headers.get("Content-Length") or "0")
                                           .strip() != "0"):
                self.close_connection = True  # a body nobody reads: not the next request
            try:
                self._check_host()
                path = urlsplit(self.path).path
                endpoint = endpoints.get(path)
                if endpoint is None:
                    if path.startswith("/api/") or self.command == "POST":
                        raise RequestRefused(HTTPStatus.NOT_FOUND,
                                             f"no such endpoint {path[:100]!r}")
                    return self._static(path)
                doc = self._check_api(endpoint)
                try:
                    answer = endpoint.handle(doc)
                except SakugaError as exc:
                    raise RequestRefused(HTTPStatus.BAD_REQUEST, str(exc)) from None
                except Exception as exc:  # a bug: one line here and in the page, not a traceback
                    print(f"sakuga-render: review server: {path} failed: "
                          f"{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
                    raise RequestRefused(HTTPStatus.INTERNAL_SERVER_ERROR,
                                         f"{path} failed ({type(exc).__name__}: {exc})") from None
                self._json(HTTPStatus.OK, answer)
            except RequestRefused as exc:
                self._refuse(exc)

        def _static(self, path: str) -> None:
            target = _static_path(root, path)
            try:
                f = open(target, "rb")  # noqa: SIM115 - closed below
            except OSError:
                raise RequestRefused(HTTPStatus.NOT_FOUND, "no such file") from None
            with f:
                size = os.fstat(f.fileno()).st_size
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", self.guess_type(target))
                self.send_header("Content-Length", str(size))
                self.send_header("Last-Modified",
                                 email.utils.formatdate(os.fstat(f.fileno()).st_mtime, usegmt=True))
                self.end_headers()
                if self.command != "HEAD":
                    self.copyfile(f, self.wfile)

        def do_GET(self):
            self._route()

        def do_HEAD(self):
            self._route()

        def do_POST(self):
            self._route()

    return Handler


class _Server(ThreadingHTTPServer):
    daemon_threads = True

    def handle_error(self, request, client_address):
        exc = sys.exc_info()[1]
        if isinstance(exc, (ConnectionError, TimeoutError)):
            return  # the client went away or stopped sending: nothing to answer
        print(f"sakuga-render: review server: a request from {client_address[0]} failed: "
              f"{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)


def make_server(folder: Path, endpoints: Mapping[str, Endpoint], port: int = 8024, *,
                hosts: Iterable[str] = (), quiet: bool = False) -> ThreadingHTTPServer:
    """A server of ``folder`` and ``endpoints`` listening on ``127.0.0.1:port`` (0: a free
    port), accepting the ``Host`` names of `allowed_hosts` (``hosts``: ``--host``)."""
    try:
        server = _Server(("127.0.0.1", port), SimpleHTTPRequestHandler)
    except OSError as exc:
        raise OutputError(f"cannot listen on 127.0.0.1:{port} ({exc.strerror}); choose another "
                          "--port (0 picks a free one)") from None
    server.RequestHandlerClass = _handler_class(
        folder, endpoints, allowed_hosts(server.server_address[1], hosts), quiet)
    return server


def serve_folder(folder: Path, endpoints: Mapping[str, Endpoint], port: int = 8024, *,
                 hosts: Iterable[str] = (), quiet: bool = False,
                 ready: Callable[[str], None] | None = None) -> None:
    """Serve `make_server`'s server until interrupted; ``ready`` is called with the URL once
    it listens."""
    server = make_server(folder, endpoints, port, hosts=hosts, quiet=quiet)
    if ready is not None:
        ready(f"http://127.0.0.1:{server.server_address[1]}/")
    try:
        server.serve_forever()
    finally:
        server.server_close()
