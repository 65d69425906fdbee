"""gazeiga.ga.tournament: the knockout bracket and the fitness of eq. 2-3."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gazeiga.ga.config import IGAConfig, n_rounds
from gazeiga.ga.tournament import Match, Result, first_round, fitness_vector, next_round, tournament_fitness
from gazeiga.seeding import rng_for


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def play(ids, decide, placement_rng):
    """Run a whole bracket; decide(match) -> (winner, clearly)."""
    results, matches = [], first_round(ids, placement_rng)
    while True:
        rnd = [Result(m, w, m.b if w == m.a else m.a, c)
               for m in matches for w, c in [decide(m)]]
        results += rnd
        if len(rnd) == 1:
            return results
        matches = next_round(rnd, placement_rng)


def test_bracket_sizes_8_4_2_1():
    ids = list(range(8))
    r = rng(0)
    counts, matches = [], first_round(ids, r)
    while True:
        counts.append(len(matches))
        assert [m.number for m in matches] == list(range(1, len(matches) + 1))
        assert len({m.round for m in matches}) == 1
        if len(matches) == 1:
            break
        matches = next_round([Result(m, m.a, m.b, False) for m in matches], r)
    assert counts == [4, 2, 1]
    assert [len(first_round(range(n), rng(1))) for n in (2, 4, 16, 32)] == [1, 2, 8, 16]
    assert n_rounds(8) == 3 and n_rounds(2) == 1


def test_first_round_pairs_in_bracket_order():
    ids = ["a", "b", "c", "d", "e", "f", "g", "h"]
    matches = first_round(ids, rng(3))
    assert [m.round for m in matches] == [1] * 4
    assert [{m.a, m.b} for m in matches] == [{"a", "b"}, {"c", "d"}, {"e", "f"}, {"g", "h"}]


def test_next_round_pairs_winners_of_2k_and_2k_plus_1():
    r1 = [Match(1, 1, 0, 1), Match(1, 2, 3, 2), Match(1, 3, 4, 5), Match(1, 4, 6, 7)]
    winners = [1, 3, 4, 7]
    res = [Result(m, w, (m.a if w == m.b else m.b), False) for m, w in zip(r1, winners)]
    nxt = next_round(list(reversed(res)), rng(0))       # order of the results does not matter
    assert [(m.round, m.number) for m in nxt] == [(2, 1), (2, 2)]
    assert [{m.a, m.b} for m in nxt] == [{1, 3}, {4, 7}]
    final = next_round([Result(nxt[0], 3, 1, True), Result(nxt[1], 4, 7, False)], rng(0))
    assert len(final) == 1 and {final[0].a, final[0].b} == {3, 4} and final[0].round == 3
    with pytest.raises(ValueError, match="final"):
        next_round([Result(final[0], 3, 4, False)], rng(0))
    with pytest.raises(ValueError, match="incomplete"):
        next_round(res[1:], rng(0))
    with pytest.raises(ValueError, match="power of two"):
        next_round(res[:3], rng(0))
    with pytest.raises(ValueError, match="mix rounds"):
        next_round(res[:2] + [Result(nxt[0], 3, 1, True)], rng(0))


def test_placement_balanced_and_reproducible():
    left_first = 0
    for seed in range(2000):
        left_first += sum(m.a == 2 * (m.number - 1) for m in first_round(range(8), rng_for(seed, 0, "placement", 1)))
    n = 2000 * 4
    assert abs(left_first - n / 2) < 4 * np.sqrt(n / 4)
    a = first_round(range(8), rng_for(5, 2, "placement", 1))
    b = first_round(range(8), rng_for(5, 2, "placement", 1))
    assert a == b
    sides = {tuple(m.a for m in first_round(range(8), rng(s))) for s in range(50)}
    assert len(sides) > 8


def test_match_and_result_validate():
    with pytest.raises(ValueError):
        Match(1, 1, 3, 3)
    with pytest.raises(ValueError):
        Match(0, 1, 1, 2)
    with pytest.raises(ValueError):
        Match(1, 0, 1, 2)               # match numbers count from 1
    m = Match(1, 1, 1, 2)
    with pytest.raises(ValueError, match="winner"):
        Result(m, 1, 5, True)
    with pytest.raises(ValueError, match="winner"):
        Result(m, 1, 1, True)
    with pytest.raises(ValueError, match="bool"):
        Result(m, 1, 2, "yes")
    with pytest.raises(ValueError, match="distinct"):
        first_round([1, 1, 2, 3], rng(0))
    with pytest.raises(ValueError, match="power of two"):
        first_round(range(6), rng(0))


# --------------------------------------------------------------------------------------- fitness

def figure5_like(clear: dict[tuple[int, int], bool]) -> list[Result]:
    """Champion 7 beats 6 (r1), 4 (r2), 0 (final); 0 beats 1 and 2; 2 beats 3; 4 beats 5.
    Sides are set by hand, some swapped, so the winner is never identified by its side."""
    spec = [  # (round, index, left, right, winner)
        (1, 0, 1, 0, 0), (1, 1, 2, 3, 2), (1, 2, 5, 4, 4), (1, 3, 7, 6, 7),
        (2, 0, 0, 2, 0), (2, 1, 4, 7, 7),
        (3, 0, 7, 0, 7),
    ]
    out = []
    for rnd, idx, left, right, w in spec:
        m = Match(rnd, idx + 1, left, right)
        out.append(Result(m, w, right if w == left else left, clear[(rnd, idx)]))
    return out


ALL_KEYS = [(1, 0), (1, 1), (1, 2), (1, 3), (2, 0), (2, 1), (3, 0)]


def test_fitness_all_clear():
    f = tournament_fitness(figure5_like({k: True for k in ALL_KEYS}), IGAConfig())
    # 7: champion 10; 0, 4, 6 lost to 7: 10-3 = 7; 1, 2 lost to 0, 5 to 4: 7-3 = 4; 3 lost to 2: 4-3 = 1
    assert f == {7: 10, 0: 7, 4: 7, 6: 7, 1: 4, 2: 4, 5: 4, 3: 1}
    assert all(type(v) is int for v in f.values())


def test_fitness_all_narrow():
    f = tournament_fitness(figure5_like({k: False for k in ALL_KEYS}), IGAConfig())
    assert f == {7: 10, 0: 9, 4: 9, 6: 9, 1: 8, 2: 8, 5: 8, 3: 7}


def test_fitness_mixed():
    clear = {(3, 0): True, (2, 1): False, (2, 0): True,
             (1, 0): False, (1, 1): True, (1, 2): True, (1, 3): False}
    f = tournament_fitness(figure5_like(clear), IGAConfig())
    # 0: 10-3 = 7; 4: 10-1 = 9; 6: 10-1 = 9; 2: 7-3 = 4; 1: 7-1 = 6; 3: 4-3 = 1; 5: 9-3 = 6
    assert f == {7: 10, 0: 7, 4: 9, 6: 9, 2: 4, 1: 6, 3: 1, 5: 6}
    f2 = tournament_fitness(figure5_like(clear), IGAConfig(e_champion=20, e_wide=5, e_narrow=2))
    assert f2 == {7: 20, 0: 15, 4: 18, 6: 18, 2: 10, 1: 13, 3: 5, 5: 13}


def test_fitness_order_of_results_irrelevant():
    res = figure5_like({k: True for k in ALL_KEYS})
    assert tournament_fitness(res[::-1], IGAConfig()) == tournament_fitness(res, IGAConfig())


def test_fitness_rejects_incomplete_bracket():
    res = figure5_like({k: True for k in ALL_KEYS})
    cfg = IGAConfig()
    bad = {
        "no final": res[:-1],
        "missing r1 match": res[1:],
        "duplicate match": res + [res[0]],
        "empty": [],
        "only round 1": res[:4],
    }
    for name, results in bad.items():
        with pytest.raises(ValueError):
            tournament_fitness(results, cfg)
    # round 2 pairing an individual that lost in round 1
    wrong = res[:4] + [Result(Match(2, 1, 1, 2), 1, 2, True)] + res[5:]
    with pytest.raises(ValueError, match="bracket mismatch"):
        tournament_fitness(wrong, cfg)
    # a complete 4-bracket is not a bracket of the config's 8
    four = play([0, 1, 2, 3], lambda m: (m.a, True), rng(0))
    with pytest.raises(ValueError, match="population"):
        tournament_fitness(four, cfg)
    assert sorted(tournament_fitness(four, IGAConfig(population=4)).values()) == [4, 7, 7, 10]


@st.composite
def brackets(draw):
    depth = draw(st.integers(1, 4))
    n = 2 ** depth
    narrow = draw(st.integers(1, 3))
    wide = draw(st.integers(narrow + 1, narrow + 4))
    champ = depth * wide + draw(st.integers(1, 5))
    cfg = IGAConfig(population=n, e_champion=champ, e_wide=wide, e_narrow=narrow, elites=0)
    ids = draw(st.permutations(list(range(100, 100 + n))))
    left_wins = draw(st.lists(st.booleans(), min_size=n - 1, max_size=n - 1))
    clearly = draw(st.lists(st.booleans(), min_size=n - 1, max_size=n - 1))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    calls = iter(range(n - 1))

    def decide(m):
        i = next(calls)
        return (m.a if left_wins[i] else m.b), clearly[i]

    return cfg, ids, play(ids, decide, rng(seed))


@settings(max_examples=150, deadline=None)
@given(brackets())
def test_fitness_properties(case):
    cfg, ids, results = case
    f = tournament_fitness(results, cfg)
    assert set(f) == set(ids)
    champion = results[-1].winner
    assert f[champion] == cfg.e_champion
    assert all(v > 0 for v in f.values())
    assert all(f[i] < f[champion] for i in ids if i != champion)
    for r in results:
        assert f[r.loser] == f[r.winner] - (cfg.e_wide if r.clearly else cfg.e_narrow)


def test_fitness_vector():
    assert fitness_vector({"a": 3, "b": 7}, ["b", "a"]).tolist() == [7.0, 3.0]
