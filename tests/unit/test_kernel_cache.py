"""The compiled integrator's numba cache follows the kernels it compiles in (tenscli.dop853._drop_stale_cache).

numba keys a cached function to its own file; tenscli.dop853 inlines tenscli.dynamics_kernels, so an
edit of the kernels must drop the integrator's cache. Checked on a scratch cache directory.
"""

import hashlib
from pathlib import Path

from tenscli import dop853, dynamics_kernels


def test_an_edit_of_the_kernels_drops_the_integrator_cache(tmp_path, monkeypatch):
    monkeypatch.setattr(dop853.integrate._cache, "_cache_path", str(tmp_path))
    compiled = tmp_path / "dop853.integrate-261.py311.1.nbc"
    other = tmp_path / "dynamics_kernels.segment-262.py311.1.nbc"
    for f in (compiled, other):
        f.write_bytes(b"compiled")
    (tmp_path / "dop853.kernels.sha256").write_text("the hash of an older dynamics_kernels.py")
    dop853._drop_stale_cache()
    assert not compiled.exists() and other.exists()  # only this module's cache: the kernels' own is numba's
    digest = hashlib.sha256(Path(dynamics_kernels.__file__).read_bytes()).hexdigest()
    assert (tmp_path / "dop853.kernels.sha256").read_text() == digest
    compiled.write_bytes(b"compiled again")
    dop853._drop_stale_cache()  # unchanged kernels: the cache stays
    assert compiled.exists()
