"""Slack means L_t <= L_t0 (issue 16, Section 2.1, MuJoCo's spring dead band), checked independently of
:mod:`tenscli.dynamics.slack` on ``tenscli simulate`` artifacts.

Two closed-loop runs of the thesis plan with its controller: the thesis run (1.5 s; no tendon goes slack, and
tendon 9 is stretched without force from 1.000197 to 1.000266 s: the damping term clamped, issue 16's false
slack report) and 0.15 s with a 300 N pulse at node 12 in y from 0.05 to 0.06 s, in which 25 intervals of
slack open and close (the structure rings after the pulse). The expected classification comes from the
stored nodal positions and rest lengths only: L_t = |p_j - p_i| in the test, and in MuJoCo the exported
model's spatial tendons at those positions (``tenscli.mjcf``) against the upper end of their spring's dead
band ``[0, L_t0]``, within which MuJoCo applies no spring force.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from tests.conftest import run_cli

#: Elongations within this of 0 [m] may be classified either way (float64 rounding of lengths of about 0.3 m).
ROUNDING = 1e-12
#: Sample times within this of an interval's end may fall on either side of it [s].
AT_BOUNDARY = 1e-9
PULSE = "12y=300@0.05:0.06"


def _simulate(tmp_path_factory, plan, controller, name, *options):
    out = tmp_path_factory.mktemp(name) / "sim.h5"
    done = run_cli("simulate", plan, "--controller", controller, "-o", out, "--json", "-q", *options)
    assert done.returncode == 0, done.stderr
    return out, json.loads(done.stdout)


@pytest.fixture(scope="module")
def thesis_run(thesis_plan, thesis_controllers, tmp_path_factory):
    return _simulate(tmp_path_factory, thesis_plan, thesis_controllers, "slack_thesis")


@pytest.fixture(scope="module")
def pulse_run(thesis_plan, thesis_controllers, tmp_path_factory):
    return _simulate(tmp_path_factory, thesis_plan, thesis_controllers, "slack_pulse", "--t-end", "0.15",
                     "--disturbance", PULSE)


@pytest.fixture(params=["thesis_run", "pulse_run"])
def run(request):
    return request.getfixturevalue(request.param)


def _read(path):
    import h5py

    with h5py.File(path, "r") as f:
        d = {name: f[name][()] for name in (
            "time", "positions", "rest_lengths", "tendon_lengths", "elongations", "tendon_forces", "slack", "clamped",
            "structure/tendons", "slack_intervals/tendon", "slack_intervals/start", "slack_intervals/end",
            "slack_intervals/open", "clamp_intervals/tendon", "clamp_intervals/start", "clamp_intervals/end")}
    ends = d["structure/tendons"] - 1
    P = d["positions"]
    d["L"] = np.linalg.norm(P[:, ends[:, 1]] - P[:, ends[:, 0]], axis=2)  # Eq. (2.4), from the positions only
    d["e"] = d["L"] - d["rest_lengths"]
    return d


def _inside(d, group: str) -> tuple[np.ndarray, np.ndarray]:
    """(n_s, n_t): samples inside an interval of ``group``, and samples within AT_BOUNDARY of one's ends."""
    t = d["time"]
    inside = np.zeros(d["slack"].shape, bool)
    near = np.zeros_like(inside)
    for i, a, b in zip(d[f"{group}/tendon"] - 1, d[f"{group}/start"], d[f"{group}/end"]):
        inside[:, i] |= (t >= a) & (t <= b)
        near[:, i] |= (np.abs(t - a) < AT_BOUNDARY) | (np.abs(t - b) < AT_BOUNDARY)
    return inside, near


def test_the_stored_slack_is_l_not_above_l0_at_every_sample(run):
    d = _read(run[0])
    np.testing.assert_allclose(d["tendon_lengths"], d["L"], rtol=1e-14, atol=0)
    expected = d["e"] <= 0.0
    differ = (d["slack"] == 1) != expected
    assert not np.any(differ & (np.abs(d["e"]) > ROUNDING)), np.argwhere(differ)[:5]
    # a slack tendon carries no force; a clamped one is stretched and carries none: the two never meet
    assert np.all(d["tendon_forces"][d["slack"] == 1] == 0.0)
    assert not np.any((d["slack"] == 1) & (d["clamped"] == 1))
    clamped = (d["tendon_forces"] <= 0.0) & (d["e"] > 0.0)
    differ = (d["clamped"] == 1) != clamped
    assert not np.any(differ & (np.abs(d["e"]) > ROUNDING)), np.argwhere(differ)[:5]


def test_the_slack_intervals_hold_exactly_the_samples_with_l_not_above_l0(run):
    d = _read(run[0])
    inside, near = _inside(d, "slack_intervals")
    differ = inside != (d["e"] <= 0.0)
    assert not np.any(differ & ~near & (np.abs(d["e"]) > ROUNDING)), np.argwhere(differ)[:5]
    # event resolution: an interval starts after the last taut sample before it and ends before the next taut one
    t = d["time"]
    for i, a, b, still in zip(d["slack_intervals/tendon"] - 1, d["slack_intervals/start"], d["slack_intervals/end"],
                              d["slack_intervals/open"]):
        assert a <= b and (still == 0 or b == t[-1])
        k = int(np.searchsorted(t, a))  # the first sample at or after the start: slack, the one before taut
        assert t[k] - a < t[1] - t[0] + AT_BOUNDARY and d["e"][k, i] <= ROUNDING
        assert k == 0 or d["e"][k - 1, i] > -ROUNDING
        j = int(np.searchsorted(t, b, side="right"))  # the first sample after the end: taut, the one before slack
        assert b - t[j - 1] < t[1] - t[0] + AT_BOUNDARY and d["e"][j - 1, i] <= ROUNDING
        assert j == t.size or d["e"][j, i] > -ROUNDING
    # the summary reports the artifact's intervals
    events = [(e["tendon"], e["from [s]"]) for e in run[1]["slack_events"]]
    assert events == list(zip(d["slack_intervals/tendon"].tolist(), d["slack_intervals/start"].tolist()))


def test_the_pulse_makes_tendons_slack(pulse_run):
    d = _read(pulse_run[0])
    # the check above is not empty: many tendons go slack after the pulse, and every interval holds samples
    assert d["slack_intervals/tendon"].size >= 10 and np.count_nonzero(d["e"] <= 0.0) >= 100
    inside, _ = _inside(d, "slack_intervals")
    assert np.any(inside, axis=0).sum() >= 5


def test_tendon_9_is_stretched_not_slack_at_1_0002_s(thesis_run):
    d = _read(thesis_run[0])
    k = int(np.argmin(np.abs(d["time"] - 1.0002)))
    assert abs(d["time"][k] - 1.0002) < 1e-9
    e9 = d["e"][k, 8]
    assert 1e-7 < e9 < 1e-6  # +0.22 micrometres (issue 16): stretched
    assert d["slack"][k, 8] == 0 and d["clamped"][k, 8] == 1 and d["tendon_forces"][k, 8] == 0.0
    slack, _ = _inside(d, "slack_intervals")
    clamped, _ = _inside(d, "clamp_intervals")
    assert not slack[k, 8] and clamped[k, 8]
    summary = thesis_run[1]
    assert not [e for e in summary["slack_events"] if e["tendon"] == 9 and e["from [s]"] <= 1.0002
                and (e["to [s]"] is None or e["to [s]"] >= 1.0002)]
    assert [e for e in summary["clamp_events"] if e["tendon"] == 9 and e["from [s]"] <= 1.0002 <= e["to [s]"]]


def _mujoco_lengths(path, samples: np.ndarray):
    """MuJoCo's tendon lengths (n, n_t) [m] at the stored positions of ``samples`` (indices), and its dead-band upper
    ends at the stored rest lengths, in the exported model (:func:`tenscli.mjcf.to_mjcf`, springs): qpos at each
    sample by Gauss-Newton on the node sites (``mj_jacSite``), from the previous sample's."""
    mujoco = pytest.importorskip("mujoco")
    from tenscli import mjcf
    from tenscli.artifacts import read_artifact

    art = read_artifact(path, "simulate")
    P, L0 = art.data["positions"], art.data["rest_lengths"]
    s = replace(art.structure(), nodes=np.asarray(P[0]))
    model, data = mjcf.load_model(s, L0[0])
    sites = mjcf.node_site_ids(model, s.n_nodes)
    jac = np.zeros((3, model.nv))
    lengths, upper = np.empty((samples.size, s.n_tendons)), np.empty((samples.size, s.n_tendons))
    for n, k in enumerate(samples):
        for _ in range(10):
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            r = (P[k] - data.site_xpos[sites, : s.dim]).reshape(-1)
            if np.max(np.abs(r)) < 1e-14:
                break
            rows = []
            for site in sites:
                mujoco.mj_jacSite(model, data, jac, None, int(site))
                rows.append(jac[: s.dim].copy())
            mujoco.mj_integratePos(model, data.qpos, np.linalg.lstsq(np.vstack(rows), r, rcond=None)[0], 1.0)
        assert np.max(np.abs(r)) < 1e-12, (k, np.max(np.abs(r)))
        mjcf.set_rest_lengths(model, data, s, L0[k])
        mujoco.mj_fwdPosition(model, data)
        lengths[n] = data.ten_length
        upper[n] = model.tendon_lengthspring[:, 1]
    assert np.all(model.tendon_lengthspring[:, 0] == 0.0)
    return lengths, upper


def test_mujoco_s_dead_band_classifies_the_samples_alike(run):
    d = _read(run[0])
    t = d["time"]
    # every sample of the pulse run; of the thesis run every 10th, and each one from 0.99 to 1.01 s (tendon 9)
    stride = 1 if t.size <= 2000 else 10
    samples = np.flatnonzero((np.arange(t.size) % stride == 0) | ((t >= 0.99) & (t <= 1.01)))
    lengths, upper = _mujoco_lengths(run[0], samples)
    np.testing.assert_array_equal(upper, d["rest_lengths"][samples])
    mujoco_slack = lengths <= upper  # inside [0, L_t0]: no spring force in MuJoCo
    differ = mujoco_slack != (d["slack"][samples] == 1)
    assert not np.any(differ & (np.abs(lengths - upper) > ROUNDING)), np.argwhere(differ)[:5]
    np.testing.assert_allclose(lengths, d["L"][samples], rtol=0, atol=1e-13)


def test_the_rest_lengths_slack_is_judged_against_are_described_as_commanded(thesis_run):
    import h5py

    with h5py.File(thesis_run[0], "r") as f:
        L0, description = f["rest_lengths"][()], str(f["rest_lengths"].attrs["description"])
        commanded = f["feedforward_rest_lengths"][()] + f["feedback_effort"][()]
    np.testing.assert_array_equal(L0, commanded)
    assert "feedforward" not in description and "commanded" in description, description
