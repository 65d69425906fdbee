"""How many votes a match takes: a fixed quorum, or `auto`, which asks for another vote only while the
answers so far leave the match undecided. Pure.

A vote scores +2 +1 -1 -2 from A's side (`votes.VOTE_SCORE`). With `k` votes of total score `S` an
auto quorum calls the match decided when `k >= max_votes`, or when `|S + prior| >= boundary`: a sequential
test on the panel's total score with a constant boundary. The default boundary 2 is the rule of issue 29:
one clear vote (A-1, B-1) decides, one narrow vote (A-2, B-2) asks for a second, two votes that agree
decide and two that disagree ask for a third. `prior` is what an engine already believes about the match
in the same units (a model's predicted log-odds of A being preferred, times `model_weight`); 0 for the
paper engine. `exponent` > 0 makes it a test on the mean instead: `|S| >= boundary * k ** exponent`.

`doubt` > 0 is the value-of-information rule for an engine that holds a belief about the match (a
`Belief`: its model's mean and sd of the utility difference of A over B, and how much the match matters
to its ranking): the belief is taken as a normal prior on that difference, each vote as a Bradley-Terry
observation of it (a clear one counting `clear_weight` votes), and the match is decided once
`stakes ** self.stakes * P(the posterior's order of A and B is wrong) < doubt`: another vote is asked
for where the model is unsure of the order and the pair may be the model's best. Without a belief
(the first generation, an engine with none) the boundary rule decides. It is an option of `simulate`
and the benchmark (`bench_iga.py --quorums --quorum-rules doubt=D,stakes=S`), not of a run (a run's
journal holds no `doubt`): on held-out cases it did not beat the default (benchmarks/README.md).

Which matches a rater should vote on next (`to_vote`): the undecided ones the rater has not answered,
the most needed first: fewest votes, then the smallest `|S + prior|` (the most split), then by number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

from gazeiga.ga.votes import VOTE_SCORE
from gazeiga.values import is_number, is_whole

AUTO = "auto"
MAX_VOTES = 3            # the default cap of an auto quorum
BOUNDARY = 2.0           # |total score| that decides a match (chosen on the tuning ideals, benchmarks/README.md)
EXPONENT = 0.0           # 0: a boundary on the total (a sequential test); 0.5: on the mean, scaled by sqrt(k)
MODEL_WEIGHT = 0.0       # the assisted model's predicted log-odds that count as votes' score (0: votes alone)
DOUBT = 0.0              # the value-of-information rule's threshold (0: off; see the module doc)
STAKES = 1.0             # how strongly the match's stakes (Belief.stakes) scale its doubt


@dataclass(frozen=True)
class Belief:
    """An engine's belief about a match before its votes: the utility difference of A over B has mean
    `mean` and sd `sd` (vote-noise units: a difference of 1 wins 73% of votes); `stakes` in [0, 1], how
    much the pair matters to the engine's ranking (the chance that A or B is its best); a clear vote
    counts as `clear_weight` votes."""

    mean: float
    sd: float
    stakes: float = 1.0
    clear_weight: float = 2.0

    def doubt(self, scores: Sequence[int]) -> float:
        """P(the order of A and B is wrong) after votes scoring `scores` (from A's side): the normal prior
        times each vote's `sigmoid(+-d) ** weight`, by Laplace's approximation at the mode (Newton in 1-D)."""
        var = max(self.sd, 1e-6) ** 2
        signs = [1.0 if s > 0 else -1.0 for s in scores]
        weights = [self.clear_weight if abs(s) >= 2 else 1.0 for s in scores]
        d = self.mean
        for _ in range(30):
            grad, curv = -(d - self.mean) / var, 1.0 / var
            for sign, w in zip(signs, weights):
                p = 1.0 / (1.0 + math.exp(-sign * d)) if abs(d) < 700 else float(sign * d > 0)
                grad += w * sign * (1.0 - p)
                curv += w * p * (1.0 - p)
            step = grad / curv
            d += step
            if abs(step) < 1e-10:
                break
        return 0.5 * math.erfc(abs(d) * math.sqrt(curv) / math.sqrt(2.0))


@dataclass(frozen=True)
class Quorum:
    """A match's quorum: `votes` raters (a fixed quorum), or `votes = None` for auto with at most
    `max_votes` votes and the decision rule's `boundary`, `exponent` and `model_weight` (module doc)."""

    votes: int | None = 1
    max_votes: int = MAX_VOTES
    boundary: float = BOUNDARY
    exponent: float = EXPONENT
    model_weight: float = MODEL_WEIGHT
    doubt: float = DOUBT
    stakes: float = STAKES

    def __post_init__(self) -> None:
        if self.votes is not None and not is_whole(self.votes, minimum=1):
            raise ValueError(f"a fixed quorum is a whole number of votes >= 1, got {self.votes!r}")
        if not is_whole(self.max_votes, minimum=1):
            raise ValueError(f"the cap of an auto quorum must be a whole number of votes >= 1, got {self.max_votes!r}")
        for name in ("boundary", "exponent", "model_weight", "doubt", "stakes"):
            if not is_number(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(f"quorum {name} must be a number >= 0, got {getattr(self, name)!r}")

    @classmethod
    def parse(cls, quorum, max_votes: int = MAX_VOTES, **rule) -> "Quorum":
        """`quorum` as given by a user or a journal: a whole number >= 1, or "auto" (then `max_votes` is
        its cap). ValueError says what is allowed."""
        if isinstance(quorum, str) and quorum.strip().lower() == AUTO:
            return cls(None, max_votes, **rule)
        text = str(quorum).strip()
        if isinstance(quorum, bool) or not (is_whole(quorum, minimum=1) or text.isdigit() and int(text) >= 1):
            raise ValueError(f"quorum {quorum!r}: give a whole number of votes >= 1, or auto")
        return cls(int(text))

    @property
    def auto(self) -> bool:
        return self.votes is None

    @property
    def cap(self) -> int:
        """The most votes a match can need."""
        return self.max_votes if self.auto else self.votes

    @property
    def label(self) -> str:
        """For people: `2` or `auto (1 to 3 votes)`."""
        return f"auto (1 to {self.max_votes} votes)" if self.auto else str(self.votes)

    def encode(self) -> object:
        """What a journal stores as `quorum`: the number, or "auto"."""
        return AUTO if self.auto else self.votes

    @property
    def uses_belief(self) -> bool:
        """Whether the rule asks the engine what it believes about a match (`Belief`, or its mean)."""
        return self.auto and (self.model_weight > 0 or self.doubt > 0)

    def _belief(self, prior) -> Belief | None:
        return prior if isinstance(prior, Belief) and self.doubt > 0 else None

    def evidence(self, scores: Sequence[int], prior=0.0) -> float:
        """`|S + prior|`: how far the votes so far (and the engine's belief) lean to one side; under the
        value-of-information rule `-log` of the match's weighted doubt (larger: surer)."""
        belief = self._belief(prior)
        if belief is not None:
            return -math.log(max(belief.stakes ** self.stakes * belief.doubt(scores), 1e-300))
        mean = prior.mean if isinstance(prior, Belief) else prior
        return abs(sum(scores) + self.model_weight * mean)

    def decided(self, scores: Sequence[int], prior=0.0) -> bool:
        """Whether a match whose votes score `scores` (from A's side) needs no more votes; `prior`: the
        engine's belief about it (a `Belief`, or the mean of one), 0 for none."""
        k = len(scores)
        if not self.auto:
            return k >= self.votes
        if k == 0:
            return False
        if k >= self.max_votes:
            return True
        if self._belief(prior) is not None:        # -log of the weighted doubt, against -log of the threshold
            return self.evidence(scores, prior) > -math.log(self.doubt)
        return self.evidence(scores, prior) >= self.boundary * k ** self.exponent - 1e-12

    def why(self, codes: Sequence[str], prior: float = 0.0) -> str:
        """Why a match with these votes waits for another, or that it is decided, for people."""
        scores = [VOTE_SCORE[c] for c in codes]
        k = len(codes)
        said = f" ({', '.join(codes)})" if codes else ""
        if self.decided(scores, prior):
            return f"decided{said}"
        if not self.auto:
            return f"waits for {self.votes - k} more vote{'s' if self.votes - k > 1 else ''} (quorum {self.votes}){said}"
        if k == 0:
            return "waits for a first vote"
        if k == 1:
            return f"waits for a second vote: the first was narrow{said}"
        sides = {c[0] for c in codes}
        lean = "split" if len(sides) > 1 else "narrow"
        return f"waits for vote {k + 1} of at most {self.max_votes}: the {k} votes are {lean}{said}"


def to_vote(votes_by_match: Mapping[int, Iterable], rater: str, quorum: Quorum,
            priors: Mapping[int, float] | None = None) -> list:
    """The open matches `rater` should vote on next, the most needed first (module doc): every match
    that is not decided and that `rater` has not answered. `votes_by_match`: match number -> its
    `Vote`s; `priors`: match number -> an engine's belief (see `Quorum.evidence`), default 0."""
    need = []
    for number, vs in votes_by_match.items():
        vs = list(vs)
        if any(v.rater == rater for v in vs):
            continue
        scores = [VOTE_SCORE[v.vote] for v in vs]
        prior = (priors or {}).get(number, 0.0)
        if not quorum.decided(scores, prior):
            need.append((len(scores), quorum.evidence(scores, prior) if scores else math.inf, number))
    return [number for *_, number in sorted(need)]
