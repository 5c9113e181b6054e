"""The loader's fast path for plain number lists reads exactly what the YAML parser reads."""

import pytest
import yaml

from tenscli.model.load import _UniqueKeyLoader, _bulk_lists
from tests.conftest import STRUCTURES

TRICKY = [
    "nodes:\n  - [0, 0.5, -1e-3]   # 1\n  - [.5, +2, 3.]\n\n  # a comment\n  - [1E3, -0.0, 7]\nname: x\n",
    "nodes:\n  - [010, 1]\n",                      # YAML 1.1 octal: left to the parser
    "nodes:\n  - [1, 2]\n  - {x: 1}\n",             # not a flow list of numbers: left to the parser
    "tendons:\n  - [1, 2]\n  - [3, 4]\nbars:\n  - [1, 3]\n  - [2, 4]\n",
    "bars:\n- [1, 2]\n",                            # items at column 0: left to the parser
    "nodes: &a\n  - [1, 2]\n",                      # an anchor on the key line: left to the parser
    "nodes:\n  - [1.5, 2]\n  - [.inf, 1]\n",        # not a plain decimal number: left to the parser
    "nodes:\n  - []\n  - [1, 2]\n",
]


def _both(text):
    plain, bulk = _bulk_lists(text)
    fast = yaml.load(plain, Loader=_UniqueKeyLoader)
    if isinstance(fast, dict):
        fast.update(bulk)
    assert len(plain.split("\n")) == len(text.split("\n"))  # line numbers of messages are kept
    return yaml.load(text, Loader=_UniqueKeyLoader), fast, bulk


@pytest.mark.parametrize("text", TRICKY)
def test_fast_path_reads_what_yaml_reads(text):
    reference, fast, _ = _both(text)
    assert fast == reference
    assert [[type(v) for v in row] for row in fast.get("tendons", [])] == [[int, int]] * len(fast.get("tendons", []))


@pytest.mark.parametrize("name", ["thesis2d", "tower3d", "prism3d", "cross2d"])
def test_shipped_files_take_the_fast_path(name):
    reference, fast, bulk = _both((STRUCTURES / f"{name}.yaml").read_text())
    assert fast == reference and set(bulk) == {"nodes", "tendons", "bars"}


def test_duplicate_bulk_key_is_still_an_error():
    from tenscli.errors import StructureError
    from tenscli.model.load import parse_structure_text

    text = (STRUCTURES / "prism3d.yaml").read_text() + "nodes:\n  - [0, 0, 0]\n"
    with pytest.raises(StructureError, match="key 'nodes' given twice"):
        parse_structure_text(text, "dup.yaml")


def test_coincident_nodes_sweep_agrees_with_a_kd_tree():
    # The sweep of check_topology against scipy's k-d tree on random node sets with near-duplicates.
    import numpy as np
    from scipy.spatial import cKDTree

    from tenscli.model.structure import coincident_pair

    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(300):
        n = int(rng.integers(2, 60))
        P = rng.integers(0, 4, (n, int(rng.integers(2, 4)))).astype(float) * 0.1
        P += rng.normal(0, 1e-10, P.shape) * (rng.random((n, 1)) < 0.5)
        tol = 1e-9 * max(float(np.ptp(P, axis=0).max()), 1.0)
        reference = sorted(cKDTree(P).query_pairs(tol))
        assert coincident_pair(P, tol) == (reference[0] if reference else None)
        hits += bool(reference)
    assert 0 < hits < 300  # both outcomes occur
