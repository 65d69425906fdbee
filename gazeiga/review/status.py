"""What `gazeiga status` reports about a run: where it stands, the open matches and their votes,
the current generation, and the best individual so far."""

from __future__ import annotations


def summary(state) -> str:
    """One line for people: generations count from 1 here (file names keep gen-000)."""
    rnd = state.open_round
    total = state.config.iga.generations
    if state.finished:
        return f"finished after generation {state.finished.generation + 1} of {total}"
    if rnd is None:
        return f"generation {state.current.number + 1} of {total}: round closed"
    return f"generation {rnd.generation + 1} of {total}, round {rnd.number}: {len(rnd.matches)} open match{'es' if len(rnd.matches) > 1 else ''}"


def ballots_back(rnd) -> list:
    """Whose votes on the open round came back: per rater (by name), the matches they voted on and the
    files their votes came in (`""`: typed in `gazeiga vote`) and their sources (`events.SOURCES`)."""
    voted = {}
    for v in rnd.votes:
        voted.setdefault(v.rater, set()).add(v.match)
    return [{"rater": rater, "matches": sorted(voted[rater]), "files": rnd.ballots.get(rater, []),
             "sources": rnd.sources.get(rater, [])}
            for rater in sorted(voted)]


def status(run) -> dict:
    """Everything `gazeiga status --json` prints."""
    state, gen = run.state, run.state.current
    rnd = state.open_round
    fitness = run.fitness(gen.number)
    votes = run.votes_by_match()
    best = run.best()
    answer = run.answer()[1] if best is not None else None
    matches = []
    policy = run.config.policy
    if rnd is not None:
        open_round = run.open_round()
        waiting = set(run.missing_quorum())
        for number, match in sorted(open_round.matches.items()):
            video = open_round.videos[number]
            codes = [v.vote for v in sorted(votes[number], key=lambda v: v.rater)]
            matches.append({"match": number, "a": match.a, "b": match.b, "video": video,
                            "video_ready": (run.dir / video).exists(), "votes": len(votes[number]),
                            "raters": sorted({v.rater for v in votes[number]}), "decided": number not in waiting,
                            "why": policy.why(codes)})
    return {
        "run": run.config.run, "dir": str(run.dir), "finished": bool(state.finished),
        "generation": gen.number, "generations": run.ga_config.generations,
        "round": rnd.number if rnd else None, "quorum": run.config.quorum,
        "max_votes": policy.cap, "quorum_label": policy.label,
        "render": run.settings.to_dict(),
        "matches": matches,
        "ballots": ballots_back(rnd) if rnd is not None else [],
        "shifts": run.space.n_shifts,
        "individuals": [{"id": i, "target": " then ".join(genome.targets), "targets": list(genome.targets),
                         "genome": genome.to_dict(), "fitness": fitness.get(i), "source": ind.source}
                        for i, ind in sorted(gen.individuals.items()) for genome in [run.genome(i)]],
        "engine": run.engine.name,
        "best_so_far": None if best is None else {"generation": best[0], "id": best[1],
                                                  "genome": run.genome(best[1]).to_dict(),
                                                  "shifts": run.genome(best[1]).describe(),
                                                  "estimate": answer.estimate, "sd": answer.sd},
        "summary": summary(state),
    }
