"""`gazeiga serve`: the served review (a link per rater, votes straight into the run, the next round
rendered by itself)."""

from __future__ import annotations

import click

from gazeiga.cli.common import cli, open_run, run_argument, user_errors

LOOPBACK = ("127.0.0.1", "localhost", "::1")


@cli.command()
@run_argument
@click.option("--rater", "raters", multiple=True, metavar="NAME",
              help="A rater to give a link (repeatable); raters who have one keep it.")
@click.option("--remove-rater", "removed", multiple=True, metavar="NAME",
              help="Take a rater's link away (repeatable); the votes they gave stay.")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to listen on; 0.0.0.0 serves your LAN (put TLS in front beyond it).")
@click.option("--port", type=click.IntRange(1, 65535), default=8000, show_default=True, help="Port to listen on.")
@click.option("--workers", type=click.IntRange(1, 256), help="Render processes of each next round [default: CPU count].")
@click.option("--links-only", is_flag=True, help="Update and print the links, then exit (a running server "
                                                 "picks the change up, and its address is printed).")
@user_errors
def serve(run_dir, raters, removed, host, port, workers, links_only):
    """Serve the run's review: print one `NAME URL` line per rater and the operator's link, record
    each vote as it is given, and when every match has its quorum close the round and render the
    next one by itself. The links are kept in RUN/serve/ and stay the same across restarts; CSV
    ballots, `gazeiga vote` and `ingest` keep working on the run at the same time. Ctrl-C stops it.

    \b
    Example:
      gazeiga serve renders/trial --rater ann --rater bob --rater cem
      gazeiga serve renders/trial --rater dan --links-only     # one more rater, server running
      gazeiga serve renders/trial --remove-rater bob --links-only
    """
    from gazeiga.serve.tokens import keep_private, read_address, read_links, update_links

    run = open_run(run_dir)   # a run that cannot be read is said before any link is made
    links = update_links(run.dir, raters, removed) if raters or removed or read_links(run.dir) is None else \
        read_links(run.dir)
    keep_private(run.dir)
    running = read_address(run.dir) if links_only else None
    if running is not None:   # the links of the server that runs, wherever it listens
        host, port = running
    shown = f"[{host}]" if ":" in host else host
    base = f"http://{shown}:{port}"
    for name, token in links.raters.items():
        click.echo(f"{name}  {base}/r/{token}/")
    click.echo(f"operator  {base}/o/{links.operator}/")
    if not links.raters:
        click.echo("no raters yet: add some with --rater NAME", err=True)
    if links_only:
        return
    if host not in LOOPBACK:
        click.echo(f"serving {host}: anyone who can reach it and holds a link can vote; put TLS in front "
                   "(a reverse proxy) for anything beyond a LAN", err=True)
    _serve(run.dir, host, port, workers)


def _serve(run_dir, host: str, port: int, workers) -> None:
    from gazeiga.serve.app import serve_forever

    click.echo(f"serving {run_dir} on {host}:{port} (Ctrl-C stops)", err=True)
    serve_forever(run_dir, host, port, workers=workers)
