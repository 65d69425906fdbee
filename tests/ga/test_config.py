"""gazeiga.ga.config: the IGA settings and their checks."""

from __future__ import annotations

import numpy as np
import pytest

from gazeiga.ga.config import IGAConfig


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_default_config_is_valid():
    cfg = IGAConfig()
    assert cfg.validate() is cfg
    assert (cfg.population, cfg.generations, cfg.e_champion, cfg.e_wide, cfg.e_narrow) == (8, 10, 10, 3, 1)
    assert cfg.undx_alpha == 0.5 and cfg.undx_beta == 0.35


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(e_narrow=3, e_wide=3), "e_narrow < e_wide"),
    (dict(e_narrow=4, e_wide=3), "e_narrow < e_wide"),
    (dict(e_wide=10, e_champion=10), "e_wide < e_champion"),
    (dict(e_narrow=0), "0 < e_narrow"),
    (dict(e_narrow=-1), "0 < e_narrow"),
    (dict(e_wide=3.0), "e_wide must be a natural number"),
    (dict(e_champion=10.5), "e_champion must be a natural number"),
    (dict(e_narrow=True), "e_narrow must be a natural number"),
    (dict(e_champion=9), "must be positive"),            # 9 - 3 rounds * 3 = 0
    (dict(population=16), "must be positive"),           # 10 - 4 * 3 < 0
    (dict(population=6), "power of two"),
    (dict(population=1), "power of two"),
    (dict(population=0), "power of two"),
    (dict(population=8.0), "power of two"),
    (dict(generations=0), "generations"),
    (dict(elites=8), "elites"),
    (dict(elites=-1), "elites"),
    (dict(selection_pressure=2.5), "selection_pressure"),
    (dict(mutation_rate=-0.1), "mutation_rate"),
    (dict(undx_alpha=float("nan")), "undx_alpha"),
])
def test_config_rejects(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(")):
        IGAConfig(**kwargs).validate()


def test_config_accepts_edge_values():
    IGAConfig(e_champion=10, e_wide=3, population=8).validate()      # lowest fitness 1
    IGAConfig(population=16, e_champion=13).validate()               # 13 - 12 = 1
    IGAConfig(population=2, elites=1, e_champion=4).validate()
    IGAConfig(e_champion=np.int64(10)).validate()
