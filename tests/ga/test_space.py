import pytest

from conftest import with_genes
from gazeiga.errors import GenomeError


@pytest.mark.parametrize("changes, key", [({"blend": {"head": 1.5}}, "blend.head"), ({"target": "moon"}, "target"),
                                          ({"threshold": {"chest": 39.0}, "max": {"chest": 30.0}}, "threshold.chest")])
def test_an_invalid_genome_names_what_was_read_and_the_key_at_fault(space, demo_genome, changes, key):
    with pytest.raises(GenomeError) as error:
        space.validate(with_genes(demo_genome, **changes), where="mine.json")
    assert error.value.key == key and error.value.where == "mine.json"
    assert str(error.value) == f"mine.json: {error.value.reason}" and error.value.reason.startswith(key)
