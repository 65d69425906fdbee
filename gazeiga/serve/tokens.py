"""The links of a served review: one secret token a rater and one for the operator, kept in the run
directory (`RUN/serve/links.json`, written atomically) so the links stay the same when the server is
restarted. Tokens come from `secrets` (24 bytes: 192 bits) and are compared in constant time."""

from __future__ import annotations

import contextlib
import hmac
import json
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path

from gazeiga.errors import BallotError, Option, ReviewError
from gazeiga.fsio import atomic_write_text
from gazeiga.ga.votes import rater_name
from gazeiga.review.journal import locked

LINKS = "links.json"
ADDRESS = "server.json"     # RUN/serve/: the running server's host, port and pid
ADDRESS_FORMAT = "gazeiga-server-1"
TOKEN_BYTES = 24            # 192 bits; the issue asks for at least 128
FORMAT = "gazeiga-links-1"


def links_path(run_dir: Path | str) -> Path:
    return Path(run_dir) / "serve" / LINKS


def new_token() -> str:
    return secrets.token_urlsafe(TOKEN_BYTES)


@dataclass
class Links:
    """The operator's token and each rater's (name -> token); removed raters' names, whose old votes
    stay in the journal but whose link no longer works."""

    operator: str
    raters: dict = field(default_factory=dict)
    removed: list = field(default_factory=list)

    def who(self, token: str) -> tuple | None:
        """("operator", None) or ("rater", name) for a token, else None. Every token is compared, each
        with `hmac.compare_digest`, so the time taken tells nothing about which one nearly matched."""
        found = None
        if hmac.compare_digest(self.operator.encode(), token.encode()):
            found = ("operator", None)
        for name, known in self.raters.items():
            if hmac.compare_digest(known.encode(), token.encode()):
                found = ("rater", name)
        return found

    def encode(self) -> str:
        return json.dumps({"format": FORMAT, "operator": self.operator, "raters": self.raters,
                           "removed": self.removed}, indent=1) + "\n"


def read_links(run_dir: Path | str) -> Links | None:
    """The run's links, or None if it was never served. A damaged file is an error naming it."""
    path = links_path(run_dir)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise ReviewError(f"{path}: not a links file gazeiga wrote ({e}); move it away to make new links "
                          "(the old links then stop working)") from None
    ok = (isinstance(data, dict) and data.get("format") == FORMAT and isinstance(data.get("operator"), str)
          and isinstance(data.get("raters"), dict) and all(isinstance(v, str) for v in data["raters"].values())
          and isinstance(data.get("removed", []), list))
    if not ok:
        raise ReviewError(f"{path}: not a links file gazeiga wrote (format {FORMAT}); move it away to make new "
                          "links (the old links then stop working)")
    return Links(data["operator"], dict(data["raters"]), list(data.get("removed", [])))


def update_links(run_dir: Path | str, add=(), remove=()) -> Links:
    """Add raters (a rater who has a link keeps it), remove others (their link stops working), and
    write the file; the run's lock orders two of these. Unknown names to remove are an error."""
    add = [_name(n, Option("rater")) for n in add]
    remove = [_name(n, Option("remove-rater")) for n in remove]
    with locked(run_dir):
        links = read_links(run_dir) or Links(new_token())
        unknown = [n for n in remove if n not in links.raters]
        if unknown:
            raise ReviewError(f"{links_path(run_dir)}: no rater {unknown[0]!r} to remove (the raters: "
                              f"{', '.join(links.raters) or 'none'})")
        for name in remove:
            del links.raters[name]
            if name not in links.removed:
                links.removed.append(name)
        for name in add:
            if name not in links.raters:
                links.raters[name] = new_token()
                if name in links.removed:
                    links.removed.remove(name)
        path = links_path(run_dir)
        path.parent.mkdir(exist_ok=True)
        atomic_write_text(path, links.encode(), private=True)   # the tokens: the run owner's alone
    return links


def keep_private(run_dir: Path | str) -> None:
    """Make an existing links file readable by its owner only (a run served before this rule: 0644)."""
    path = links_path(run_dir)
    if path.exists() and path.stat().st_mode & 0o077:
        path.chmod(0o600)


def write_address(run_dir: Path | str, host: str, port: int) -> None:
    """Where this process serves the run, while it runs (RUN/serve/server.json), so a command that prints
    the links prints the address the server listens on."""
    data = {"format": ADDRESS_FORMAT, "host": host, "port": port, "pid": os.getpid()}
    atomic_write_text(Path(run_dir) / "serve" / ADDRESS, json.dumps(data) + "\n", private=True)


def clear_address(run_dir: Path | str) -> None:
    with contextlib.suppress(OSError):
        (Path(run_dir) / "serve" / ADDRESS).unlink()


def read_address(run_dir: Path | str) -> tuple | None:
    """(host, port) of the server running on the run, or None when none is (its process gone, or a file
    that is not ours: a stale or damaged address is no address)."""
    try:
        data = json.loads((Path(run_dir) / "serve" / ADDRESS).read_text(encoding="utf-8"))
        host, port, pid = data["host"], data["port"], data["pid"]
        ok = data.get("format") == ADDRESS_FORMAT and isinstance(host, str) and isinstance(port, int) and \
            isinstance(pid, int) and pid > 0
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not ok:
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        pass   # alive, another user's
    return host, port


def _name(name: str, option: Option) -> str:
    try:
        return rater_name(name)
    except BallotError as e:
        raise ReviewError(*e.parts, ": ", option, " NAME") from None
