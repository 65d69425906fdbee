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
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from gazeiga.ga.votes import MEANINGS, VOTE_KEYS
from gazeiga.review import page
from gazeiga.review.export import MANIFEST
from gazeiga.review.layout import match_name
from gazeiga.serve import operator_page
from gazeiga.serve.study import Refused, Study, check_vote_body
from gazeiga.serve.tokens import links_path, read_links

MAX_BODY = 4096                 # bytes of a vote request
RATE = (40, 5.0)                # a token's bucket: 40 requests at once, refilled at 5 a second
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


def create_app(run_dir: str | Path, *, workers: int | None = None, steward: bool = True) -> Starlette:
    """The app of one run. `steward`: run the study (close rounds, render the next) in the background."""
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
        return HTMLResponse(page.page_html(rater_view(study, name)), headers=HEADERS)

    def rater_state(request: Request) -> Response:
        return JSONResponse(rater_view(study, rater(request)), headers=HEADERS)

    def video(request: Request) -> Response:
        rater(request)
        name = request.path_params["name"]
        return FileResponse(study.pair_file(name), media_type="video/mp4",
                            headers={k: v for k, v in HEADERS.items() if k != "Cache-Control"})

    async def vote(request: Request) -> Response:
        name = rater(request)   # a lock and a few compares: no thread hop on the event loop's way
        same_origin(request)
        if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
            raise Refused(415, "a vote is sent as application/json")
        body = check_vote_body(_json(await read_body(request)))
        if body.get("rater", name) != name:
            raise Refused(403, f"this link votes as {name}, not as {body['rater']}")
        return JSONResponse(await asyncio.wrap_future(study.vote(name, body)), headers=HEADERS)

    def operator_home(request: Request) -> Response:
        operator(request)
        return HTMLResponse(operator_page.page_text(study, gate.links), headers=HEADERS)

    def operator_status(request: Request) -> Response:
        operator(request)
        return JSONResponse(operator_page.report(study, gate.links), headers=HEADERS)

    def fitness(request: Request) -> Response:
        operator(request)
        return Response(operator_page.fitness_png(study), media_type="image/png", headers=HEADERS)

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
        return FileResponse(export / name, filename=name, headers=HEADERS)

    routes = [
        Route("/r/{token}/", rater_page), Route("/r/{token}/state", rater_state),
        Route("/r/{token}/vote", vote, methods=["POST"]), Route("/r/{token}/{name}", video),
        Route("/o/{token}/", operator_home), Route("/o/{token}/status.json", operator_status),
        Route("/o/{token}/fitness.png", fitness), Route("/o/{token}/export/{index:int}", export_file),
    ]

    def lifespan(app):
        class Span:
            async def __aenter__(self):
                if steward:
                    study.start()

            async def __aexit__(self, *exc):
                study.stop()
        return Span()

    app = Starlette(routes=routes, exception_handlers={Refused: refused, 404: not_found, 405: not_allowed},
                    lifespan=lifespan)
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
    """The body, at most MAX_BODY bytes (Refused 413 as soon as it is longer, whatever it claims)."""
    length = request.headers.get("content-length")
    if length is not None and (not length.isdigit() or int(length) > MAX_BODY):
        raise Refused(413, f"the body is over {MAX_BODY} bytes")
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY:
            raise Refused(413, f"the body is over {MAX_BODY} bytes")
    return body


def _json(body: bytes):
    try:
        return json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise Refused(400, "the body is not JSON") from None


async def refused(request: Request, e: Refused) -> Response:
    return JSONResponse({"error": e.reason}, status_code=e.status, headers=HEADERS)


async def not_found(request: Request, e) -> Response:
    return JSONResponse({"error": "no such page"}, status_code=404, headers=HEADERS)


async def not_allowed(request: Request, e) -> Response:
    return JSONResponse({"error": "method not allowed"}, status_code=405, headers=HEADERS)


def serve_forever(run_dir: str | Path, host: str, port: int, *, workers: int | None = None) -> None:
    """Serve the run with uvicorn until stopped (Ctrl-C, SIGTERM)."""
    import uvicorn

    uvicorn.run(create_app(run_dir, workers=workers), host=host, port=port, log_level="warning",
                server_header=False, limit_concurrency=400, timeout_keep_alive=10,
                h11_max_incomplete_event_size=16384)
