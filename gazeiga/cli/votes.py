"""The raters' commands: ballot (a CSV to fill), review (a browser page that saves one), ingest (filled CSVs
back), vote (in this terminal)."""

from __future__ import annotations

import shlex

import click

from gazeiga.cli.common import cli, open_run, plural, run_argument, user_errors, worded
from gazeiga.errors import BallotError
from gazeiga.ga.votes import VOTE_KEYS, rater_name  # 1 = A-1 ... 4 = B-1, shared with the review page


@cli.command("ballot")
@run_argument
@click.option("-o", "--out", type=click.Path(dir_okay=False, allow_dash=True),
              help="CSV to write (- or none: standard output).")
@click.option("--rater", default="", help="Prefill the rater column.")
@user_errors
def ballot_command(run_dir, out, rater):
    """Write the open round as a ballot CSV with an empty vote column: only the matches that still need a
    vote (from --rater, if given: never one that rater answered).

    \b
    Raters fill `vote` with A-1 (A clearly better), A-2, B-2 or B-1 (B clearly better).
    Example:
      gazeiga ballot renders/demo -o ann.csv --rater ann
    """
    from gazeiga.formats import ballot_csv

    open_round = open_run(run_dir).ballot_round(rater)
    if out and out != "-":
        ballot_csv.write_ballot(out, open_round, rater)
        click.echo(f"wrote {out}: {plural(len(open_round.matches), 'match')}")
    else:
        click.echo(ballot_csv.ballot_text(open_round, rater), nl=False)


@cli.command()
@run_argument
@click.option("--rater", required=True, help="The rater the page is for (written in every row of the ballot).")
@click.option("-o", "--out", type=click.Path(file_okay=False),
              help="The folder to write [default: RUN/review/gNNN-rR-NAME].")
@user_errors
def review(run_dir, rater, out):
    """Write a review folder for one rater: a page to open in any browser (no network, nothing to
    install) with the pair videos of the open round's matches that still need that rater's vote, that
    saves a ballot CSV for `gazeiga ingest`.

    \b
    Zip it, mail it, or put it on a shared drive or web server. Writing it again for the same
    rater replaces it (answers already given stay in the rater's browser).
    Example:
      gazeiga review renders/demo --rater ann
      gazeiga ingest renders/demo demo-g000-r1-ann.csv     # when the ballot comes back
    """
    from gazeiga.review.page import build_review

    folder = build_review(open_run(run_dir), rater, out)
    how = "hard-linked" if not folder.copied else "copied" if not folder.linked else \
        f"{folder.linked} hard-linked, {folder.copied} copied"
    click.echo(f"wrote {folder.path}: index.html and {plural(folder.matches, 'pair video')} ({how})")
    click.echo(f"for {rater.strip()}: open index.html in a browser, rate every match, press \"Download ballot\" "
               f"and send back {folder.ballot_name}")
    click.echo(f"then: gazeiga ingest {shlex.quote(str(run_dir))} {shlex.quote(folder.ballot_name)}")


def _quorum_line(run) -> str:
    missing = run.missing_quorum()
    if missing:
        return (f"still short of the quorum {run.config.policy.label}: {plural(len(missing), 'match')} "
                f"({', '.join(map(str, missing))}); see `gazeiga status {shlex.quote(str(run.dir))}`")
    return f"every match has its quorum: gazeiga advance {shlex.quote(str(run.dir))}"


@cli.command()
@run_argument
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--replace", is_flag=True, help="Let a rater's new answer replace an earlier different one.")
@click.option("--rater", default=None, help="Rater for rows whose rater column is empty.")
@user_errors
def ingest(run_dir, files, replace, rater):
    """Validate whole ballot CSVs, then record their votes (a bad file records nothing).

    \b
    Example:
      gazeiga ingest renders/demo ann.csv bob.csv
    """
    run = open_run(run_dir)
    done = run.desk.ingest(list(files), replace=replace, default_rater=rater)
    for notice in done["notices"]:
        click.echo(f"note: {notice}", err=True)
    click.echo(f"recorded {plural(done['added'], 'vote')}; {done['unchanged']} already recorded")
    click.echo(_quorum_line(run))


def player_command() -> list | None:
    """The video player as a command line ($GAZEIGA_PLAYER, else xdg-open), None if there is none; a
    one-line error if GAZEIGA_PLAYER names a program that does not exist."""
    import os
    import shlex
    import shutil

    setting = os.environ.get("GAZEIGA_PLAYER")
    if not setting:
        found = shutil.which("xdg-open")
        return [found] if found else None
    try:
        words = shlex.split(setting)
    except ValueError as e:
        raise click.ClickException(f"GAZEIGA_PLAYER: {setting!r} is not a command line ({e}); e.g. 'mpv --loop'")
    if not words or shutil.which(words[0]) is None:
        program = words[0] if words else setting
        raise click.ClickException(f"GAZEIGA_PLAYER: {program}: no such program; set GAZEIGA_PLAYER to a video "
                                   "player, e.g. 'mpv --loop', or leave out --play")
    return words


def _play(player: list | None, path) -> None:
    import subprocess

    if player is None:
        click.echo("  (no player: set GAZEIGA_PLAYER, e.g. 'mpv --loop', or open the file yourself)")
        return
    try:
        subprocess.Popen([*player, str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError as e:
        click.echo(f"  (cannot start {player[0]}: {e.strerror}; open the file yourself)")


@cli.command()
@run_argument
@click.option("--rater", required=True, help="Your name (one vote per rater per match).")
@click.option("--play", is_flag=True, help="Open each pair with $GAZEIGA_PLAYER or xdg-open.")
@user_errors
def vote(run_dir, rater, play):
    """Rate the open round in this terminal: keys 1-4, s to skip, q to quit (or end the input).

    \b
    1 = A-1 (A clearly better)   2 = A-2 (A better)
    3 = B-2 (B better)           4 = B-1 (B clearly better)
    Example:
      gazeiga vote renders/demo --rater ann --play
    """
    run = open_run(run_dir)
    rater = rater_name(rater)
    open_round = run.open_round()
    player = player_command() if play else None
    run.desk.check_writable()   # a read-only run says so before the rater watches anything
    todo = run.matches_to_vote(rater)  # what still needs this rater's vote, the most needed first
    click.echo(f"generation {open_round.generation + 1} round {open_round.round}: "
               f"{plural(len(todo), 'match')} to rate")
    recorded = 0
    for n, m in enumerate(todo, start=1):
        match = open_round.matches[m]
        video = run.dir / open_round.videos[m]
        click.echo(f"\nmatch {m} ({n}/{len(todo)}): A = individual {match.a}, B = individual {match.b}\n  {video}")
        if play:
            _play(player, video)
        try:
            key = click.prompt("  1 A clearly / 2 A / 3 B / 4 B clearly / s skip / q quit",
                               type=click.Choice([*VOTE_KEYS, "s", "q"]), show_choices=False)
        except click.Abort:   # end of input (or Ctrl-C): stop here, keeping what was recorded
            click.echo("\ninput ended")
            break
        if key == "q":
            break
        if key != "s":
            try:
                run.desk.record_vote(rater, m, VOTE_KEYS[key], shown=(open_round.generation, match))
            except BallotError as e:  # other raters decided it while this one watched
                click.echo(f"  not recorded: {worded(e)}")
                continue
            recorded += 1
            click.echo(f"  recorded {VOTE_KEYS[key]}")
    click.echo(f"\n{plural(recorded, 'vote')} recorded; " + _quorum_line(run))
