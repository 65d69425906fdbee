"""The served review as an ASGI app (starlette): a rater's page, its state and videos and its votes
under `/r/<token>/`, the operator's page under `/o/<token>/`. Nothing else answers: no static folder,
no directory listing, no path from a request ever reaches the file system (videos are looked up by
match id in the open round, export files by their index in the export's manifest).

Every refused request gets a 4xx and a short reason and changes nothing: an unknown token (404), a
body that is not JSON or over `MAX_BODY` bytes (400, 413), a vote from another site (403: the Origin
or Referer must be this server, Sec-Fetch-Site same-origin when the browser sends it), a vote as
another rater (403) or on a closed match (409), too many requests on one token (429)."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from starlette.routing import Route

from gazeiga.ga.votes import MEANINGS, VOTE_KEYS
from gazeiga.review import page
from gazeiga.review.export import MANIFEST
from gazeiga.review.layout import match_name
from gazeiga.serve import operator_page
from gazeiga.serve.requests import Refused, parse_vote
from gazeiga.serve.study import Study
from gazeiga.serve.tokens import clear_address, links_path, read_links, write_address

MAX_BODY = 4096                 # bytes of a vote request
BODY_TIMEOUT_S = 10.0           # a body must arrive whole within this (a shorter one than it claims is cut off)
VOTE_WAIT_S = 15.0              # a vote not answered by the recorder within this gets 503 (the page sends it again)
RATE = (40, 5.0)                # a token's bucket: 40 requests at once, refilled at 5 a second
# Sent on every response, by the server (`serve_forever`), so its own answers (a 503 when busy, a 400 for a
# request that is not HTTP) carry them as the app's do.
HEADERS = {"X-Content-Type-Options": "nosniff", "Referrer-Policy": "same-origin", "Cache-Control": "no-store",
           "X-Frame-Options": "DENY",
           "Content-Security-Policy": "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
                                      "media-src 'self'; img-src 'self'; connect-src 'self'; frame-ancestors 'none'; "
                                      "base-uri 'none'; form-action 'none'"}


class Gate:
    """Who a token is (the links file, re-read when it changes: `gazeiga serve --rater` adds raters to a
    running study) and each token's rate limit."""

    def __init__(self, run_dir: Path):
        self.path = links_path(run_dir)
        self.lock = threading.Lock()
        self._stamp, self.links = None, None
        self._buckets = {}

    def who(self, token: str) -> tuple:
        with self.lock:
            stamp = self.path.stat().st_mtime_ns if self.path.exists() else None
            if stamp != self._stamp:
                self.links, self._stamp = read_links(self.path.parent.parent), stamp
            found = self.links.who(token) if self.links is not None and len(token) < 100 else None
            if found is None:
                raise Refused(404, "no such link (it was mistyped, or the rater was removed)")
            self._spend(token)
            return found

    def _spend(self, token: str) -> None:
        now = time.monotonic()
        capacity, per_s = RATE
        level, then = self._buckets.get(token, (capacity, now))
        level = min(capacity, level + (now - then) * per_s)
        if level < 1:
            raise Refused(429, "too many requests on this link: wait a moment")
        self._buckets[token] = (level - 1, now)


def create_app(run_dir: str | Path, *, workers: int | None = None, steward: bool = True,
               address: tuple | None = None) -> Starlette:
    """The app of one run. `steward`: run the study (close rounds, render the next) in the background;
    `address` (host, port): where it is served, kept in RUN/serve/ while it runs (`gazeiga.serve.tokens`)."""
    study = Study(run_dir, workers=workers)
    gate = Gate(study.dir)

    def rater(request: Request) -> str:
        role, name = gate.who(request.path_params["token"])
        if role != "rater":
            raise Refused(404, "no such link (it was mistyped, or the rater was removed)")
        return name

    def operator(request: Request) -> None:
        if gate.who(request.path_params["token"])[0] != "operator":
            raise Refused(404, "no such link (it was mistyped, or the rater was removed)")

    def rater_page(request: Request) -> Response:
        if not request.url.path.endswith("/"):
            raise Refused(404, "no such page")
        name = rater(request)
        return HTMLResponse(page.page_html(rater_view(study, name)))

    def rater_state(request: Request) -> Response:
        return JSONResponse(rater_view(study, rater(request)))

    def video(request: Request) -> Response:
        rater(request)
        return FileResponse(study.pair_file(request.path_params["name"]), media_type="video/mp4")

    async def vote(request: Request) -> Response:
        name = rater(request)   # a lock and a few compares: no thread hop on the event loop's way
        same_origin(request)
        if request.headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
            raise Refused(415, "a vote is sent as application/json")
        checked = parse_vote(_json(await read_body(request)), name)
        waiting = asyncio.wrap_future(study.vote(checked))
        try:   # shielded: a vote the recorder takes late is still recorded, and the page learns it by polling
            return JSONResponse(await asyncio.wait_for(asyncio.shield(waiting), VOTE_WAIT_S))
        except asyncio.TimeoutError:
            raise Refused(503, "the vote was not answered in time and may not be recorded; try again") from None

    def slash(request: Request) -> Response:
        """`/r/<token>` of a known token: to its page, by a path (never a host taken from the request)."""
        gate.who(request.path_params["token"])
        return RedirectResponse(request.url.path + "/", status_code=307)

    def operator_home(request: Request) -> Response:
        operator(request)
        return HTMLResponse(operator_page.page_text(study, gate.links))

    def operator_status(request: Request) -> Response:
        operator(request)
        return JSONResponse(operator_page.report(study, gate.links))

    def fitness(request: Request) -> Response:
        operator(request)
        return Response(operator_page.fitness_png(study), media_type="image/png")

    def export_file(request: Request) -> Response:
        operator(request)
        export = study.run.layout.export
        try:
            names = json.loads((export / MANIFEST).read_text(encoding="utf-8"))["files"]
            name = names[request.path_params["index"]]
        except (OSError, ValueError, KeyError, IndexError, TypeError):
            raise Refused(404, "no such export file") from None
        if not isinstance(name, str) or "/" in name or name.startswith(".") or not (export / name).is_file():
            raise Refused(404, "no such export file")
        return FileResponse(export / name, filename=name)

    routes = [
        Route("/r/{token}/", rater_page), Route("/r/{token}/state", rater_state),
        Route("/r/{token}/vote", vote, methods=["POST"]), Route("/r/{token}/{name}", video),
        Route("/o/{token}/", operator_home), Route("/o/{token}/status.json", operator_status),
        Route("/o/{token}/fitness.png", fitness), Route("/o/{token}/export/{index:int}", export_file),
        Route("/r/{token}", slash), Route("/o/{token}", slash),
    ]

    def lifespan(app):
        class Span:
            async def __aenter__(self):
                if address is not None:
                    write_address(study.dir, *address)
                if steward:
                    study.start()

            async def __aexit__(self, *exc):
                study.stop()
                if address is not None:
                    clear_address(study.dir)
        return Span()

    app = Starlette(routes=routes, exception_handlers={Refused: refused, 404: not_found, 405: not_allowed},
                    lifespan=lifespan)
    app.router.redirect_slashes = False   # its redirect names the Host header's host; `slash` redirects by path
    app.state.study = study
    return app


def rater_view(study: Study, rater: str) -> dict:
    """The rater page's data (`gazeiga.review.page.page_data` of the open round, its videos named by
    match id) with `serve`: the phase, what to tell the rater, and their answers so far."""
    phase, open_round, mine = study.rater_parts(rater)
    base = {"format": page.PAGE_FORMAT, "run": study.run.config.run, "rater": rater, "generation": 0, "round": 0,
            "answers": [{"key": k, "code": c, "label": MEANINGS[c]} for k, c in VOTE_KEYS.items()], "matches": []}
    if open_round is not None:
        base = page.page_data(open_round, rater)
        for m in base["matches"]:
            match = open_round.matches[m["match"]]
            m.update(file=f"{match_name(open_round.generation, open_round.round, m['match'])}.mp4",
                     a=match.a, b=match.b)
    message = phase["message"]
    if phase["phase"] == "open" and not base["matches"]:
        message = ("No match of this round needs your vote now; the page goes on by itself when the next round "
                   "is ready.")
    elif phase["phase"] == "open" and len(mine) == len(base["matches"]):
        message = ("You have rated every match of this round; the next round starts by itself when every "
                   "match has its votes (you can still change an answer).")
    base["serve"] = {"phase": phase["phase"], "message": message, "key": f"{base['generation']}-{base['round']}",
                     "votes": {k: v for k, (v, _) in mine.items()}, "comments": {k: c for k, (_, c) in mine.items()},
                     "state": "state", "vote": "vote", **{k: phase[k] for k in ("clips", "pairs") if k in phase}}
    return base


def same_origin(request: Request) -> None:
    """Refused(403) unless the request comes from a page of this server: Sec-Fetch-Site, when sent, is
    same-origin, and the Origin (or, without one, the Referer) names this host."""
    host = request.headers.get("host", "")
    site = request.headers.get("sec-fetch-site")
    if site is not None and site != "same-origin":
        raise Refused(403, f"a vote must come from this server's page (Sec-Fetch-Site: {site[:20]})")
    origin = request.headers.get("origin") or request.headers.get("referer")
    if not origin or urlsplit(origin).netloc != host or not host:
        raise Refused(403, "a vote must come from this server's page (Origin/Referer)")


async def read_body(request: Request) -> bytes:
    """The body, at most MAX_BODY bytes (Refused 413 as soon as it is longer, whatever it claims), whole
    within BODY_TIMEOUT_S (Refused 408: a body shorter than its Content-Length is not waited on for ever)."""
    length = request.headers.get("content-length")
    if length is not None and (not length.isdigit() or int(length) > MAX_BODY):
        raise Refused(413, f"the body is over {MAX_BODY} bytes")

    async def whole() -> bytes:
        body = b""
        async for chunk in request.stream():
            body += chunk
            if len(body) > MAX_BODY:
                raise Refused(413, f"the body is over {MAX_BODY} bytes")
        return body

    try:
        return await asyncio.wait_for(whole(), BODY_TIMEOUT_S)
    except asyncio.TimeoutError:
        raise Refused(408, f"the body did not arrive within {BODY_TIMEOUT_S:.0f} s") from None


def _json(body: bytes):
    try:
        return json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise Refused(400, "the body is not JSON") from None


async def refused(request: Request, e: Refused) -> Response:
    return JSONResponse({"error": e.reason}, status_code=e.status)


async def not_found(request: Request, e) -> Response:
    return JSONResponse({"error": "no such page"}, status_code=404)


async def not_allowed(request: Request, e) -> Response:
    return JSONResponse({"error": "method not allowed"}, status_code=405)


def serve_forever(run_dir: str | Path, host: str, port: int, *, workers: int | None = None) -> None:
    """Serve the run with uvicorn until stopped (Ctrl-C, SIGTERM: within a few seconds, whatever is in
    flight). The server's address is kept in RUN/serve/ while it runs (`tokens.read_address`)."""
    import uvicorn

    app = create_app(run_dir, workers=workers, address=(host, port))
    config = uvicorn.Config(app, host=host, port=port, log_level="warning", server_header=False,
                            limit_concurrency=400, timeout_keep_alive=10, timeout_graceful_shutdown=3,
                            h11_max_incomplete_event_size=16384, http=_protocol(), ws="none",
                            headers=list(HEADERS.items()))
    uvicorn.Server(config).run()


def _protocol():
    """uvicorn's h11 protocol, whose answer to a request that is not HTTP (400, sent before any app) carries
    the security headers and a JSON reason as every other answer does."""
    import h11
    from uvicorn.protocols.http.h11_impl import H11Protocol

    encoded = [(k.lower().encode("latin-1"), v.encode("latin-1")) for k, v in HEADERS.items()]

    class Protocol(H11Protocol):
        def send_400_response(self, msg: str) -> None:
            body = json.dumps({"error": "not an HTTP request this server reads"}).encode()
            head = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"), *encoded]
            try:
                for event in (h11.Response(status_code=400, headers=head, reason=b"Bad Request"), h11.Data(data=body),
                              h11.EndOfMessage()):
                    self.transport.write(self.conn.send(event))
                self.transport.close()
            except h11.LocalProtocolError:   # h11 will not send it in this state: uvicorn's own answer
                super().send_400_response(msg)

    return Protocol
