"""What `lowthrust front` writes: front.csv, front.png with the cheapest, knee and fastest transfers, one CCSDS OEM
ephemeris per front point, summary.json."""
from __future__ import annotations

import datetime as dt
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.metrics import knee_index
from core.problem import Problem
from core.records import HDR
from store.solution_csv import write_csv

from .front_config import SOURCES, FrontInputs, flight_time


@dataclass
class FrontResult:
    problem: Problem
    alpha: float
    rows: np.ndarray            # front rows (HEADER columns), by tau_s
    source: np.ndarray          # index into SOURCES
    optimal: np.ndarray         # polished to a local mass optimum at its tau_s
    violation: np.ndarray       # DOP853 reference's terminal violation
    on_tau: np.ndarray          # on the front against tau_s
    on_tof: np.ndarray          # on the front against tau_s + tau_f (manifold targets)

    def marked(self) -> dict[str, int]:
        """Row indices of the cheapest, the knee and the fastest point of the tau_s front."""
        idx = np.flatnonzero(self.on_tau)
        tau, dv = self.rows[idx, HDR["tau_s"]], self.rows[idx, HDR["dv_mps"]]
        return {"cheapest": int(idx[np.argmin(dv)]), "knee": int(idx[knee_index(tau, dv)]),
                "fastest": int(idx[np.argmin(tau)])}


def write_outputs(inputs: FrontInputs, result: FrontResult, candidates: np.ndarray, progress=sys.stderr) -> dict:
    from analysis.plots import plot_front
    from workers.scenario import scenario_for

    out = inputs.out
    out.mkdir(parents=True, exist_ok=True)
    marks = result.marked()
    role = np.full(len(result.rows), "", dtype=object)
    for name, i in marks.items():
        role[i] = "+".join(filter(None, [role[i], name]))
    n = len(result.rows)
    extra = {"source": [SOURCES[s] for s in result.source], "optimal": result.optimal.astype(int).tolist(),
             "reference_violation": [repr(float(v)) for v in result.violation],
             "front_tau_s": result.on_tau.astype(int).tolist(), "front_tof": result.on_tof.astype(int).tolist(),
             "mark": list(role), "oem": [f"oem/front_{i:03d}.oem" for i in range(n)]}
    write_csv(out / "front.csv", result.rows, extra)
    scenario = scenario_for(result.problem.id)
    png = plot_front(scenario, result.alpha, candidates, result.rows, result.on_tau, result.optimal, marks,
                     flight_time(result.problem, result.rows), result.on_tof, out / "front.png")
    cfg = inputs.config
    for i in range(n):
        write_front_oem(scenario, result.alpha, result.rows[i], out / "oem" / f"front_{i:03d}.oem",
                        cfg.oem_epoch, cfg.oem_step_tu, cfg.oem_center, f"front point {i} of {n}"
                        + (f" ({role[i]})" if role[i] else ""))
    if progress is not None:
        print(f"front: wrote {out / 'front.csv'}, {png} and {n} OEM files under {out / 'oem'}", file=progress)
    return {"csv": str(out / "front.csv"), "png": str(png), "oem": str(out / "oem"),
            "summary": str(out / "summary.json")}


def write_front_oem(scenario, alpha: float, row: np.ndarray, path: Path, epoch: dt.datetime, step: float,
                    center: str, note: str) -> Path:
    """One solution row as a CCSDS OEM: its arcs (workers.ephemeris) in the inertial frame centred on the
    primary or secondary body, km and km/s, one segment per arc."""
    from store.oem import Segment, write_oem
    from workers.cr3bp import rotating_to_inertial
    from workers.ephemeris import solution_arcs

    p = scenario.problem
    body = 0 if center == "primary" else 1
    arcs = solution_arcs(scenario, alpha, row[HDR["lr1"]:HDR["lm"] + 1], row[HDR["tau_s"]], row[HDR["tau_f"]],
                         row[HDR["rf1"]:HDR["vf3"] + 1], step)
    scale = np.r_[np.full(3, p.du_km), np.full(3, p.du_km / p.tu_s)]
    segments = [Segment(a.t * p.tu_s, rotating_to_inertial(a.t, a.states, p.mu, body) * scale,
                        (f"{a.kind} arc, mass {a.mass[0] * p.m0_kg:.3f} -> {a.mass[-1] * p.m0_kg:.3f} kg",))
                for a in arcs]
    system = p.raw["system"]
    name = system["primary"] if body == 0 else system["secondary"]
    header = (f"lowthrust {p.id} alpha {alpha:g} (thrust {p.thrust_n(alpha):.4f} N): {note}",
              (f"dv {row[HDR['dv_mps']]:.3f} m/s, tau_s {row[HDR['tau_s']]:.6f} TU, "
               f"tau_f {row[HDR['tau_f']]:.6f} TU, final mass {row[HDR['m_f']]:.3f} kg"),
              (f"CR3BP {system['name']} (mu {p.mu:.12g}, DU {p.du_km:g} km, TU {p.tu_s:g} s): inertial frame "
               f"centred on {name}, axes those of the rotating frame at the epoch (x from {system['primary']} "
               f"to {system['secondary']}, z along their orbit normal); ICRF names its orientation by convention "
               "only"),
              "states from the DOP853 reference propagation of the initial costates "
              + " ".join(f"{v:.15g}" for v in row[HDR["lr1"]:HDR["lm"] + 1]))
    return write_oem(path, f"LOWTHRUST-{p.id.upper()}", name.upper(), "ICRF", epoch, segments, header)
