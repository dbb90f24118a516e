"""CCSDS OEM ephemerides of `lowthrust front`, read back by an independent parser (the `oem` package) and
compared with an independent propagation of the same solution (heyoka's optimal flow)."""
import datetime as dt

import numpy as np
import pytest
from oem import OrbitEphemerisMessage

from cluster.front_outputs import write_front_oem
from core.records import HDR
from store.oem import Segment, write_oem
from workers import cr3bp
from workers.propagator import OptimalFlow
from workers.samplers import draw
from workers.screening import Screener

EPOCH = dt.datetime(2035, 1, 1)


def _seconds(epochs):
    return np.array([(e - epochs[0]).sec for e in epochs])


def test_segments_read_back_as_written(tmp_path):
    t = np.linspace(0.0, 100.0, 11)
    y = np.column_stack([np.cos(t), np.sin(t), t, -np.sin(t), np.cos(t), np.ones_like(t)]) * 1e5
    path = write_oem(tmp_path / "a.oem", "SAT", "JUPITER", "ICRF", EPOCH,
                     [Segment(t, y, ("thrust arc",)), Segment(t + 100.0, y, ("coast arc",))], ("header",))
    msg = OrbitEphemerisMessage.open(path)
    segs = list(msg)
    assert len(segs) == 2
    assert segs[0].metadata["CENTER_NAME"] == "JUPITER" and segs[0].metadata["REF_FRAME"] == "ICRF"
    states = list(segs[0].states)
    np.testing.assert_allclose([s.position for s in states], y[:, 0:3], rtol=1e-14)
    np.testing.assert_allclose([s.velocity for s in states], y[:, 3:6], rtol=1e-14)
    np.testing.assert_allclose(_seconds([s.epoch for s in states]), t, atol=1e-6)


def test_bad_segments_are_refused(tmp_path):
    with pytest.raises(ValueError, match="increasing"):
        write_oem(tmp_path / "b.oem", "SAT", "JUPITER", "ICRF", EPOCH,
                  [Segment(np.array([1.0, 1.0]), np.zeros((2, 6)))])


def test_a_front_point_reads_back_and_re_propagates(tmp_path, europa):
    """A real Europa solution (alpha 1, ACT sample 2027 of seed 0) as an OEM: every segment parsed, converted back
    to the rotating frame and compared with heyoka's flow from the same costates; the shooting phase ends at the
    solution's terminal point and the final coast at the target orbit's reference point."""
    p = europa.problem
    lam = draw("act", europa, 1.0, 3000, np.random.default_rng(0))[2027]
    r = Screener(europa).screen(lam[None], 1.0)
    row = np.zeros(len(HDR))
    row[HDR["alpha"]], row[HDR["lr1"]:HDR["lm"] + 1] = 1.0, lam
    row[HDR["tau_s"]], row[HDR["tau_f"]] = r["tau_s"][0], r["tau_f"][0]
    row[HDR["rf1"]:HDR["vf3"] + 1], row[HDR["m_f"]] = r["terminal"][0], r["m_f"][0] * p.m0_kg
    row[HDR["dv_mps"]] = r["dv_mps"][0]
    path = write_front_oem(europa, 1.0, row, tmp_path / "front.oem", EPOCH, 0.1, "primary", "test")
    segs = list(OrbitEphemerisMessage.open(path))
    assert [s.metadata["CENTER_NAME"] for s in segs] == ["JUPITER"] * len(segs)
    assert len(segs) >= 3                                  # thrust / coast arcs and the final coast
    arc = OptimalFlow(p).propagate(europa.initial_full_state(lam), row[HDR["tau_s"]], p.tmax(1.0))
    scale = np.r_[np.full(3, p.du_km), np.full(3, p.du_km / p.tu_s)]
    t0 = segs[0].useable_start_time
    ends = []
    for seg in segs:
        states = list(seg.states)
        tau = np.array([(s.epoch - t0).sec for s in states]) / p.tu_s
        inertial = np.array([np.r_[s.position, s.velocity] for s in states]) / scale
        rot = cr3bp.inertial_to_rotating(tau, inertial, p.mu, 0)
        ends.append((tau[-1], rot[-1]))
        shooting = tau <= row[HDR["tau_s"]] + 1e-9
        if shooting.all():
            np.testing.assert_allclose(rot, arc(tau)[:, 0:6], atol=2e-7)
    tau_end, last_shooting = [e for e in ends if e[0] <= row[HDR["tau_s"]] + 1e-9][-1]
    assert tau_end == pytest.approx(row[HDR["tau_s"]], abs=1e-9)
    assert np.max(np.abs(last_shooting - r["terminal"][0])) <= 1e-4
    tau_final, end = ends[-1]
    assert tau_final == pytest.approx(row[HDR["tau_s"]] + row[HDR["tau_f"]], abs=1e-9)
    np.testing.assert_allclose(end, europa.target_orbit.state, atol=1e-7)
