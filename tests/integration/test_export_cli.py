"""``tenscli export`` (issue 19, item 2): VTK frames read back with the ``vtk`` package, CSV and Parquet tables.

Expected values are the artifacts' own datasets (node positions and forces to the last bit: the
files carry 17 significant digits) and the utilisation recomputed here from the structure's
limits, Eq. (3.12): ``F_t / (kappa A_t sigma_y)``.
"""

import csv
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tenscli.artifacts import read_artifact
from tests.conftest import STRUCTURES, run_cli


@pytest.fixture(scope="module")
def sim(thesis_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "sim.h5"
    assert run_cli("simulate", thesis_plan, "-o", out, "--t-end", "0.3", "-q").returncode == 0
    return out


def _export(artifact, fmt, out, *args):
    result = run_cli("export", artifact, "--format", fmt, "-o", out, "--json", *args)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_vtk_frames_of_a_simulation_read_back(sim, tmp_path):
    vtk = pytest.importorskip("vtkmodules.vtkIOXML")
    from vtkmodules.util.numpy_support import vtk_to_numpy

    out = tmp_path / "vtk"
    summary = _export(sim, "vtk", out, "--every", "50")
    art = read_artifact(sim, "simulate")
    d, s = art.data, art.structure()
    picked = np.arange(0, d["time"].size, 50)
    assert summary["frames"] == picked.size == 61
    entries = ET.parse(out / "shape.pvd").getroot().find("Collection").findall("DataSet")
    np.testing.assert_array_equal([float(e.get("timestep")) for e in entries], d["time"][picked])
    yield_force = s.kappa_tendon_yield * s.tendon_area * s.tendon_yield_stress
    for frame, k in ((0, 0), (30, picked[30]), (60, picked[60])):
        reader = vtk.vtkXMLPolyDataReader()
        reader.SetFileName(str(out / entries[frame].get("file")))
        reader.Update()
        poly = reader.GetOutput()
        points = vtk_to_numpy(poly.GetPoints().GetData())
        np.testing.assert_array_equal(points[:, :2], d["positions"][k])
        assert np.all(points[:, 2] == 0) and poly.GetNumberOfLines() == s.n_tendons + s.n_bars
        cells = poly.GetCellData()
        force = vtk_to_numpy(cells.GetArray("force"))
        np.testing.assert_array_equal(force[: s.n_tendons], d["tendon_forces"][k])
        np.testing.assert_allclose(vtk_to_numpy(cells.GetArray("utilisation"))[: s.n_tendons],
                                   d["tendon_forces"][k] / yield_force, rtol=1e-15)
        np.testing.assert_array_equal(vtk_to_numpy(cells.GetArray("slack"))[: s.n_tendons], d["slack"][k])
        np.testing.assert_array_equal(vtk_to_numpy(cells.GetArray("radius")),
                                      np.r_[s.tendon_radius, s.bar_outer_radius])


def test_csv_and_parquet_time_series(sim, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    _export(sim, "csv", tmp_path / "csv")
    _export(sim, "parquet", tmp_path / "pq")
    d = read_artifact(sim, "simulate").data
    with open(tmp_path / "csv" / "timeseries.csv") as fh:
        rows = list(csv.reader(fh))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    assert header[0] == "time [s]" and values.shape[0] == d["time"].size
    column = lambda name: values[:, header.index(name)]  # noqa: E731
    np.testing.assert_array_equal(column("positions:5y [m]"), d["positions"][:, 4, 1])
    np.testing.assert_array_equal(column("tendon_forces:t3 [N]"), d["tendon_forces"][:, 2])
    np.testing.assert_array_equal(column("error:11y [m]"), d["error"][:, list(d["controlled"]).index(21)])
    np.testing.assert_array_equal(column("energy/total [J]"), d["energy/total"])
    table = pq.read_table(tmp_path / "pq" / "timeseries.parquet")
    assert table.column_names == header
    np.testing.assert_array_equal(table.column("positions:5y [m]").to_numpy(), d["positions"][:, 4, 1])


def test_statics_element_table(tmp_path):
    statics = tmp_path / "statics.h5"
    assert run_cli("statics", STRUCTURES / "thesis2d.yaml", "-o", statics).returncode == 0
    _export(statics, "csv", tmp_path / "el")
    d = read_artifact(statics, "statics").data
    with open(tmp_path / "el" / "elements.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 28 and rows[0]["kind"] == "tendon" and rows[-1]["kind"] == "bar"
    forces = np.array([float(r["force_gravity [N]"]) for r in rows])
    np.testing.assert_array_equal(forces, np.r_[d["statics/gravity/tendon_forces"], d["statics/gravity/bar_forces"]])
    np.testing.assert_array_equal([float(r["utilisation [1]"]) for r in rows],
                                  np.r_[d["utilisation/tendons"], d["utilisation/bars"]])


def test_same_bytes_replaced_exports_and_refusals(sim, thesis_linear, tmp_path):
    out, again = tmp_path / "a", tmp_path / "b"
    _export(sim, "vtk", out, "--every", "300")
    _export(sim, "vtk", again, "--every", "300")
    assert (out / "shape_00005.vtp").read_bytes() == (again / "shape_00005.vtp").read_bytes()
    assert _export(sim, "vtk", out, "--every", "1000")["frames"] == 4  # a previous export is replaced whole
    assert not (out / "shape_00005.vtp").exists()
    plain = tmp_path / "mine"
    plain.mkdir()
    (plain / "notes.txt").write_text("keep")
    for args, words in (((sim, "--format", "vtk", "-o", plain), "is not a tenscli export"),
                        ((thesis_linear, "--format", "csv", "-o", tmp_path / "lin"), "no shapes to export"),
                        ((sim, "--format", "stl", "-o", tmp_path / "x"), "--format")):
        result = run_cli("export", *args)
        assert result.returncode == 2 and words in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("tenscli: error:")
    assert (plain / "notes.txt").read_text() == "keep" and not (tmp_path / "lin").exists()


def test_damaged_artifacts_are_refused(sim, tmp_path):
    import shutil

    import h5py

    for fmt in ("vtk", "csv"):
        for damage, words in (("delete", "dataset 'tendon_forces' is missing"), ("nan", "not finite")):
            copy = tmp_path / f"damaged-{damage}_{fmt}.h5"  # left out of the non-finite scan
            shutil.copy(sim, copy)
            with h5py.File(copy, "r+") as f:
                if damage == "delete":
                    del f["tendon_forces"]
                else:
                    f["tendon_forces"][5, 2] = np.nan
            out = tmp_path / f"out_{damage}_{fmt}"
            result = run_cli("export", copy, "--format", fmt, "-o", out)
            assert result.returncode == 2, result.stderr
            assert (words in result.stderr or "non-finite" in result.stderr) and len(result.stderr.strip().splitlines()) == 1
            assert not out.exists()


def test_plan_series_leave_the_structure_out_and_a_failed_replace_keeps_the_export(thesis_plan, tmp_path, monkeypatch):
    from tenscli.export import export_artifact, run

    art = read_artifact(thesis_plan, "plan")
    out = tmp_path / "plan_csv"
    export_artifact(art, "csv", out)
    with open(out / "timeseries.csv") as fh:
        header = next(csv.reader(fh))
    assert header[0] == "plan/step [1]" and not any(h.startswith("structure/") for h in header)
    assert "plan/p_ref:12y [m]" in header
    real = run.os.replace
    calls = []

    def failing(a, b):
        calls.append((a, b))
        if len(calls) == 2:  # the new export into place
            raise OSError(28, "No space left on device")
        return real(a, b)

    monkeypatch.setattr(run.os, "replace", failing)
    with pytest.raises(Exception, match="No space left"):
        export_artifact(art, "csv", out)
    assert (out / "timeseries.csv").is_file() and (out / "export.json").is_file()
