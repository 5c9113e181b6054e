"""No artifact holds a non-finite number (issue 16): every tenscli HDF5 file the test session wrote,
scanned at its end (``tests/conftest.py`` runs this test last).

Copies that a test damages on purpose (NaN put into a dataset to see it refused) are named
``damaged-*`` and left out; everything else under the session's base temporary directory that
carries the tenscli ``format`` attribute is read dataset by dataset and attribute by attribute.
"""

from __future__ import annotations

import h5py
import numpy as np

from tenscli.artifacts import FORMAT

#: The prefix of a file a test damaged on purpose (tests/integration/test_damaged_artifacts.py, test_export_cli.py).
DAMAGED = "damaged-"


def _non_finite(path) -> list[str]:
    """The datasets and attributes of one artifact that hold NaN or inf."""
    found: list[str] = []

    def bad(value) -> bool:
        data = np.asarray(value)
        return data.dtype.kind in "fc" and not np.isfinite(data).all()

    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            return found
        found += [f"attribute {key}" for key, value in f.attrs.items() if bad(value)]

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                if bad(obj[()]):
                    found.append(f"dataset {name}")
                found.extend(f"attribute {key} of {name}" for key, value in obj.attrs.items() if bad(value))

        f.visititems(visit)
    return found


def test_no_artifact_the_suite_wrote_holds_a_non_finite_value(tmp_path_factory, thesis_plan, thesis_linear,
                                                              thesis_controllers):
    # the fixtures make sure the scan sees the whole pipeline even when this test runs alone
    base = tmp_path_factory.getbasetemp()
    scanned, problems = 0, []
    for path in sorted(base.rglob("*.h5")):
        if path.name.startswith(DAMAGED) or path.name.startswith("."):
            continue
        try:
            found = _non_finite(path)
        except OSError:  # not HDF5: a truncated or text file a test wrote on purpose
            continue
        scanned += 1
        problems += [f"{path.relative_to(base)}: {what}" for what in found]
    assert scanned >= 3, f"only {scanned} artifacts under {base}"  # at least the three fixtures
    assert not problems, "\n".join(problems)
