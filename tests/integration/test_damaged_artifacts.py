"""Damaged artifacts (issue 16): a deleted, reshaped, non-finite or mislabelled dataset, or a garbage
structure attribute, is exit 2 with one line naming the file and the dataset or attribute -- for every
command that reads the artifact -- never a traceback from inside the stage."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest

from tests.conftest import run_cli


def _damaged(src, tmp_path, edit):
    path = tmp_path / f"damaged-{src.name}"  # left out of the non-finite scan (test_artifact_scan.py)
    shutil.copy(src, path)
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def _reshape(name):
    def edit(f):
        data, attrs = f[name][()], dict(f[name].attrs)
        del f[name]
        f[name] = data.reshape(data.shape[0], -1) if data.ndim > 2 else data[..., :-1]
        f[name].attrs.update(attrs)
    return edit


def _nan(name):
    def edit(f):
        data = f[name][()]
        data.flat[0] = np.nan
        f[name][...] = data
    return edit


def _unit(name):
    def edit(f):
        f[name].attrs["unit"] = "furlong"
    return edit


PLAN_CASES = {
    "deleted p_ref": (lambda f: f.__delitem__("plan/p_ref"), "dataset 'plan/p_ref' is missing"),
    "reshaped p_ref": (_reshape("plan/p_ref"), "dataset 'plan/p_ref' has shape (53, 24), expected (53, 12, 2)"),
    "NaN in p_ref": (_nan("plan/p_ref"), "dataset 'plan/p_ref' holds non-finite values"),
    "a tendon too few in the rest lengths": (_reshape("plan/rest_lengths"), "dataset 'plan/rest_lengths' has shape (53, 21), expected (53, 22)"),
    "another unit": (_unit("plan/tendon_forces"), "dataset 'plan/tendon_forces' has unit 'furlong', expected 'N'"),
    "garbage structure": (lambda f: f.attrs.__setitem__("structure", "{not json"), "attribute 'structure' is not a valid structure"),
    "no structure": (lambda f: f.attrs.__delitem__("structure"), "attribute 'structure' is missing"),
}


@pytest.mark.parametrize("case", sorted(PLAN_CASES))
@pytest.mark.parametrize("command", ["simulate", "linearize", "info"])
def test_a_damaged_plan_is_one_line_naming_the_file_and_the_dataset(thesis_plan, tmp_path, case, command):
    edit, expected = PLAN_CASES[case]
    path = _damaged(thesis_plan, tmp_path, edit)
    args = {"simulate": ("simulate", path, "--t-end", "0.01", "-o", tmp_path / "out.h5"),
            "linearize": ("linearize", path, "-o", tmp_path / "out.h5"),
            "info": ("info", path)}[command]
    result = run_cli(*args)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and lines[0].startswith(f"tenscli: error: {path}") and expected in lines[0], lines
    assert not (tmp_path / "out.h5").exists()


@pytest.mark.parametrize("name, expected", [
    ("linear/A", "dataset 'linear/A' is missing"),
    ("linear/output_names", "dataset 'linear/output_names' is missing"),
])
def test_a_damaged_linear_model_is_refused_by_synth(thesis_linear, tmp_path, name, expected):
    path = _damaged(thesis_linear, tmp_path, lambda f: f.__delitem__(name))
    result = run_cli("synth", path, "-o", tmp_path / "ctrl.h5")
    assert result.returncode == 2 and expected in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "ctrl.h5").exists()


def test_a_damaged_controller_is_refused_by_simulate(thesis_plan, thesis_controllers, tmp_path):
    path = _damaged(thesis_controllers, tmp_path, _reshape("controller/D"))
    result = run_cli("simulate", thesis_plan, "--controller", path, "--t-end", "0.01", "-o", tmp_path / "sim.h5")
    assert result.returncode == 2 and "dataset 'controller/D' has shape" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "sim.h5").exists()
