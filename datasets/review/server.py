"""The review page's HTTP server: 127.0.0.1 only, a random token on every request.

The standard library's `ThreadingHTTPServer` is enough for one reviewer on one machine:
a handful of routes, no templates, no sessions, and nothing to install or keep up to
date on a lab machine. What keeps it safe there:

- it binds 127.0.0.1, never another interface, and answers only a `Host` of
  127.0.0.1 or localhost on its own port (a page elsewhere cannot reach it through a
  DNS name that points here);
- every request carries the token printed with the URL (the `token` query parameter or
  the `X-Rig-Token` header), compared in constant time; without it the answer is 403;
- static files are a fixed list of names read from the package, never a path joined
  from the request;
- request bodies are JSON of a bounded size, validated field by field before anything
  is written; the only thing written is a label sidecar, through `datasets.labels`.
"""

import contextlib
import hmac
import secrets
import socket
import sys
import threading
import traceback
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib.resources import files
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from datasets.review.api import MAX_BODY_BYTES, ConflictError, NotFoundError, ReviewApp, dumps
from rig.errors import ConfigError, RigError

HOST = "127.0.0.1"
TOKEN_HEADER = "X-Rig-Token"
STATIC = {
    **{
        f"{name}.js": "text/javascript; charset=utf-8"
        for name in ("state", "edits", "plot", "pointer", "app")
    },
    "style.css": "text/css; charset=utf-8",
    "icon.svg": "image/svg+xml",
}
_HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": (
        "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob:; "
        "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
    ),
}


def static_files() -> dict[str, bytes]:
    """The page and its assets as shipped in the package: name → bytes."""
    folder = files("datasets.review") / "static"
    return {name: (folder / name).read_bytes() for name in ("index.html", *STATIC)}


class ReviewServer:
    """`rig label serve`: the review page of one session on 127.0.0.1.

    Use it in a `with` block, or call `close()`; `serve_forever()` answers requests on
    the calling thread until `shutdown()` is called from another.
    """

    def __init__(self, app: ReviewApp, port: int = 0, token: str | None = None) -> None:
        self.app = app
        self.token = token or secrets.token_urlsafe(24)
        self._assets = static_files()
        handler = type("ReviewHandler", (_Handler,), {"server_state": self})
        try:
            self._httpd = _Server((HOST, port), handler)
        except (OSError, OverflowError) as e:
            why = getattr(e, "strerror", None) or str(e)
            raise ConfigError(
                f"cannot listen on {HOST}:{port} ({why}); choose another port, or "
                "let the system pick a free one"
            ) from e
        self.port = self._httpd.server_address[1]

    @property
    def url(self) -> str:
        """The page's address, token included: give it to the browser as it is."""
        return f"http://{HOST}:{self.port}/?token={self.token}"

    def serve_forever(self) -> None:
        self._httpd.serve_forever(poll_interval=0.2)

    def shutdown(self) -> None:
        self._httpd.shutdown()

    def close(self) -> None:
        self._httpd.server_close()

    def __enter__(self) -> "ReviewServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def page(self) -> bytes:
        return self._assets["index.html"].replace(b"{{token}}", self.token.encode())

    def asset(self, name: str) -> bytes:
        return self._assets[name]


class _Server(ThreadingHTTPServer):
    # close() waits for the requests in flight, so a save under way when the server stops
    # is finished, not cut off with the process
    daemon_threads = False

    def __init__(self, address, handler) -> None:
        # connections open but with no request yet: a browser opens them ahead of need,
        # and each would hold close() for the handler's whole timeout (30 s after Ctrl-C).
        # Set first: a port in use makes the base class call server_close() at once.
        self._waiting: set[socket.socket] = set()
        self._waiting_lock = threading.Lock()
        self._closing = False
        super().__init__(address, handler)

    def waiting_for_request(self, connection: socket.socket, waiting: bool) -> None:
        with self._waiting_lock:
            if not waiting:
                self._waiting.discard(connection)
            elif self._closing:  # taken just before the server stopped: nothing to wait for
                _hang_up(connection)
            else:
                self._waiting.add(connection)

    def server_close(self) -> None:
        with self._waiting_lock:
            self._closing = True
            idle = list(self._waiting)
        for connection in idle:  # their handlers read an end of stream and return
            _hang_up(connection)
        super().server_close()


def _hang_up(connection: socket.socket) -> None:
    with contextlib.suppress(OSError):
        connection.shutdown(socket.SHUT_RDWR)


class _Handler(BaseHTTPRequestHandler):
    server_state: ReviewServer
    server_version = "rig-label-serve"
    sys_version = ""
    timeout = 30  # a client that stops half-way through a request frees its thread
    server: _Server

    def setup(self) -> None:
        super().setup()
        self.server.waiting_for_request(self.connection, True)

    def parse_request(self) -> bool:
        # the request line has come: from here on close() lets the request finish
        self.server.waiting_for_request(self.connection, False)
        return super().parse_request()

    def finish(self) -> None:
        self.server.waiting_for_request(self.connection, False)
        super().finish()

    def do_GET(self) -> None:  # noqa: N802 (the standard library's name)
        self._answer("GET")

    def do_POST(self) -> None:  # noqa: N802
        self._answer("POST")

    def _answer(self, method: str) -> None:
        state = self.server_state
        url = urlsplit(self.path)
        if not self._host_is_ours():
            return self._text(HTTPStatus.FORBIDDEN, "this server answers only 127.0.0.1")
        if not self._token_is_good(url.query):
            return self._text(
                HTTPStatus.FORBIDDEN,
                "a token is needed: open the address `rig label serve` printed, token and all",
            )
        parts = url.path.strip("/").split("/") if url.path.strip("/") else []
        try:
            match (method, parts):
                case ("GET", []):
                    self._send(HTTPStatus.OK, "text/html; charset=utf-8", state.page())
                case ("GET", ["static", name]) if name in STATIC:
                    self._send(HTTPStatus.OK, STATIC[name], state.asset(name))
                case ("GET", ["api", "session"]):
                    self._json(HTTPStatus.OK, state.app.session())
                case ("GET", ["api", "trials", n]):
                    self._json(HTTPStatus.OK, state.app.trial(_number(n)))
                case ("GET", ["api", "trials", n, "frames", k]):
                    jpeg = state.app.frame(_number(n), _number(k))
                    self._send(HTTPStatus.OK, "image/jpeg", jpeg)
                case ("POST", ["api", "trials", n, "review"]):
                    body = self._body()
                    self._json(HTTPStatus.OK, state.app.review(_number(n), body))
                case ("GET" | "POST", _):
                    raise NotFoundError(f"nothing here: {url.path}")
        except NotFoundError as e:
            self._json(HTTPStatus.NOT_FOUND, {"error": str(e)})
        except ConflictError as e:
            self._json(HTTPStatus.CONFLICT, {"error": str(e)})
        except _BodyError as e:
            self._json(e.status, {"error": str(e)})
        except RigError as e:
            self._json(HTTPStatus.BAD_REQUEST, {"error": str(e)})
        except Exception as e:  # the reviewer sees it, and the terminal keeps the traceback
            traceback.print_exc(file=sys.stderr)
            self._json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": f"{type(e).__name__}: {e}"})

    def _host_is_ours(self) -> bool:
        port = self.server_state.port
        return self.headers.get("Host", "") in (f"{HOST}:{port}", f"localhost:{port}")

    def _token_is_good(self, query: str) -> bool:
        given = self.headers.get(TOKEN_HEADER)
        if given is None:
            values = parse_qs(query, max_num_fields=8).get("token", [])
            given = values[0] if len(values) == 1 else ""
        return hmac.compare_digest(given.encode(), self.server_state.token.encode())

    def _body(self) -> bytes:
        kind = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if kind != "application/json":
            raise _BodyError(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "send the review as JSON")
        length = self.headers.get("Content-Length")
        if length is None or not (length.isascii() and length.isdigit()):
            raise _BodyError(HTTPStatus.LENGTH_REQUIRED, "a review needs its Content-Length")
        if int(length) > MAX_BODY_BYTES:
            raise _BodyError(
                HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"a review is at most {MAX_BODY_BYTES} bytes"
            )
        return self.rfile.read(int(length))

    def _json(self, status: HTTPStatus, payload: dict) -> None:
        self._send(status, "application/json", dumps(payload))

    def _text(self, status: HTTPStatus, text: str) -> None:
        self._send(status, "text/plain; charset=utf-8", text.encode() + b"\n")

    def _send(self, status: HTTPStatus, kind: str, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        for name, value in _HEADERS.items():
            self.send_header(name, value)
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:
        """Keep the terminal quiet, and the token out of it (the request line holds it)."""


class _BodyError(RigError):
    def __init__(self, status: HTTPStatus, message: str) -> None:
        super().__init__(message)
        self.status = status


def _number(text: str) -> int:
    if not (text.isascii() and text.isdigit()) or len(text) > 6:
        raise NotFoundError(f"{text!r} is not a trial or frame number")
    return int(text)


def serve(session_dir: Path, port: int = 0, reviewer: str = "") -> ReviewServer:
    """A review server for `session_dir`, listening (call `serve_forever()` to answer)."""
    return ReviewServer(ReviewApp(session_dir, reviewer), port)
