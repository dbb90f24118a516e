"""Screening throughput on one core: one JSON line with ms per sample of the batch (SIMD-lane) screening and
the share of it spent propagating; with --scalar the scalar-integrator screening of the same samples in the
same run beside it (the ratio and whether both give the same feasible set); with --exact-check the slow exact
run's feasible set (fine grid, dense target set, tolerance 1e-12, every candidate refined, scalar). With
--sampler dm --model CKPT the samples are the model's (near-feasible ones, which run alongside the target for
tens of TU: the costly case); with --bound-baseline the same samples screened with the candidates' lower bounds
from |r|_2 / sqrt(6) alone beside it (the refinements the weighted bound saves); with --tree-baseline beside a
target k-d tree of scipy's default build (median splits, compact nodes). With --coarse-tolerances the coarse
pass alone at each looser integrator tolerance: its time, and how far its grid states stray from the problem
tolerance's, everywhere and within NEAR_NU of the target set (what a candidate margin would have to absorb).
With --integrator-floor the problem's integrator alone, without events or grid, each sample propagated over the
screening's horizon on the lanes and on the scalar integrator: what the stepping costs before anything the
screening adds (no switch: the throttle stays at its start, so the arcs are not the screening's, their step
counts are reported beside), then on the screening's lanes with its events, and with its coarse grid.

    .venv/bin/python benchmarks/screening.py --problem europa_dro --alpha 1.0 --samples 10000 --scalar --exact-check
    .venv/bin/python benchmarks/screening.py --alpha 0.9 --samples 600 --sampler dm --model out/models/europa_laptop.pt
    .venv/bin/python benchmarks/screening.py --alpha 0.9 --samples 2000 --sampler dm --bound-baseline \
        --model out/campaigns/europa_laptop.zarr/models/round_2.pt
    .venv/bin/python benchmarks/screening.py --alpha 0.75 --samples 2000 --sampler dm --tree-baseline \
        --model out/campaigns/europa_laptop.zarr/models/round_2.pt
    .venv/bin/python benchmarks/screening.py --samples 2000 --coarse-tolerances 1e-9 1e-8 1e-7 1e-6
    .venv/bin/python benchmarks/screening.py --samples 3000 --scalar --integrator-floor
"""
from __future__ import annotations

import argparse
import json
import time

import heyoka as hy
import numpy as np

from core.problem import load_problem
from workers.batch_flow import BatchFlow
from workers.propagator import STATE_NAMES, initial_throttles, optimal_rhs_exprs
from workers.samplers import draw
from workers.scenario import build_scenario, scenario_for
from workers.screening import Screener

NEAR_NU = 0.05                 # grid points this close to the target set (inf-norm) are the ones a margin guards


def timed_screen(screener: Screener, lam: np.ndarray, alpha: float, delta: float) -> tuple[dict, dict]:
    """Screen lam on this core; the per-sample CPU time in total and in the coarse propagation alone."""
    p = screener.problem
    t0 = time.process_time()
    result = screener.screen(lam, alpha, delta)
    total = time.process_time() - t0
    t0 = time.process_time()
    screener.propagate(lam, p.tmax(alpha), screener.grid(p.tau_s_max(alpha)))
    prop = time.process_time() - t0
    return result, {"ms_per_sample_per_core": round(total / len(lam) * 1e3, 4),
                    "ms_propagation": round(prop / len(lam) * 1e3, 4),
                    "propagation_share": round(prop / total, 3), "passed": int(result["feasible"].sum())}


def coarse_tolerances(screener: Screener, lam: np.ndarray, alpha: float, tols: list[float]) -> dict:
    """Per looser tolerance: the coarse pass's CPU ms per sample, and the inf-norm deviation [NU] of its grid
    states from those at the problem's tolerance (the largest; the largest and 99th percentile over samples of
    each sample's largest within NEAR_NU of the target), and how many samples stop differently."""
    p, target = screener.problem, screener.scenario.target
    times, tmax = screener.grid(p.tau_s_max(alpha)), p.tmax(alpha)
    y0s = np.array([screener.scenario.initial_full_state(x) for x in lam])

    def coarse(flow: BatchFlow) -> tuple[list, float]:
        flow.grids(y0s[:p.lanes], times, tmax)                          # compile outside the timing
        t0 = time.process_time()
        arcs = flow.grids(y0s, times, tmax)
        return arcs, (time.process_time() - t0) / len(lam) * 1e3

    ref, ref_ms = coarse(BatchFlow(p, p.lanes))             # the screening's (the integrator is cached)
    out = {f"{p.tol:g}": {"ms_propagation": round(ref_ms, 4)}}
    for tol in tols:
        arcs, ms = coarse(BatchFlow(p, p.lanes, tol))
        every, near, stops = [0.0], [0.0], 0
        for (a, _, s_a), (b, _, s_b) in zip(ref, arcs):
            stops += (s_a != s_b) or (len(a) != len(b))
            m = min(len(a), len(b))
            if m == 0:
                continue
            dev = np.abs(a[:m, 0:6] - b[:m, 0:6]).max(axis=1)
            d, _ = target.query(a[:m, 0:6], upper=np.full(m, NEAR_NU))
            every.append(float(dev.max()))
            near.append(float(dev[d < NEAR_NU].max()) if np.any(d < NEAR_NU) else 0.0)
        out[f"{tol:g}"] = {"ms_propagation": round(ms, 4), "speedup": round(ref_ms / ms, 2),
                           "deviation_max": float(max(every)), "deviation_near_max": float(max(near)),
                           "deviation_near_p99": float(np.percentile(near, 99)), "stops_differ": int(stops)}
    return out


def integrator_floor(screener: Screener, lam: np.ndarray, alpha: float) -> dict:
    """The problem's flow on its batch integrator (the screening's lanes) and on the scalar one, with no events
    and no grid, every sample from 0 to the horizon: CPU ms and Taylor steps per sample."""
    p = screener.problem
    ys = hy.make_vars(*STATE_NAMES)
    system = list(zip(ys, optimal_rhs_exprs(ys, p.mu, p.c, p.planar)[0]))
    full = np.array([screener.scenario.initial_full_state(x) for x in lam])
    _, sigma = initial_throttles(full, p.c, p.planar)
    t_end, tmax = p.tau_s_max(alpha), p.tmax(alpha)
    out = {}
    for lanes in (p.lanes, 1):
        if lanes > 1:
            ta = hy.taylor_adaptive_batch(system, np.ones((14, lanes)), pars=np.zeros((2, lanes)), tol=p.tol,
                                          fast_math=p.fast_math)
        else:
            ta = hy.taylor_adaptive(system, [1.0] * 14, pars=[0.0, 0.0], tol=p.tol, fast_math=p.fast_math)
        steps = 0
        t0 = time.process_time()
        for lo in range(0, len(full), lanes):
            part = np.resize(np.arange(lo, min(lo + lanes, len(full))), lanes)   # idle last lanes repeat samples
            if lanes > 1:
                ta.set_time(np.zeros(lanes))
                ta.state[:], ta.pars[0], ta.pars[1] = full[part].T, tmax, sigma[part]
                ta.propagate_until(np.full(lanes, t_end))
                steps += sum(int(r[3]) for r in ta.propagate_res)
            else:
                ta.time = 0.0
                ta.state[:], ta.pars[:] = full[part[0]], [tmax, sigma[part[0]]]
                steps += int(ta.propagate_until(t_end)[3])
        ms = (time.process_time() - t0) / len(full) * 1e3
        out["batch" if lanes > 1 else "scalar"] = {"ms_per_sample": round(ms, 4),
                                                  "steps_per_sample": round(steps / (len(full) + (-len(full)) % lanes), 1)}
    out["batch_over_scalar"] = round(out["scalar"]["ms_per_sample"] / out["batch"]["ms_per_sample"], 2)
    # the screening's own lanes, step by step towards its coarse pass: with the switch and stop events to the
    # horizon (no grid), then on the coarse grid
    flow = BatchFlow(p, p.lanes)
    t0 = time.process_time()
    flow.states_at(full, np.full(len(full), t_end), tmax)
    out["batch_with_events_ms"] = round((time.process_time() - t0) / len(lam) * 1e3, 4)
    t0 = time.process_time()
    flow.grids(full, screener.grid(t_end), tmax)
    out["batch_with_events_on_grid_ms"] = round((time.process_time() - t0) / len(lam) * 1e3, 4)
    return out


def exact_feasible(problem: str, alpha: float, lam: np.ndarray, delta: float) -> np.ndarray:
    p = load_problem(problem)
    sc = build_scenario(p, samples=200_000)
    scr = Screener(sc, tol=1e-12, grid_dt=p.grid_dt / 10, exact=True, lanes=1)
    return scr.screen(lam, alpha, delta)["feasible"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--problem", default="europa_dro")
    ap.add_argument("--alpha", type=float, default=1.0)
    ap.add_argument("--sampler", default="act", help="act, us, or dm (with --model)")
    ap.add_argument("--model", default=None, help="checkpoint the dm sampler draws from")
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--delta", type=float, default=None)
    ap.add_argument("--scalar", action="store_true", help="also screen with the scalar integrator (reference)")
    ap.add_argument("--exact-check", action="store_true", help="compare the feasible set with a slow exact run")
    ap.add_argument("--bound-baseline", action="store_true",
                    help="also screen with the candidates' bounds from |r|_2 / sqrt(6) alone (no weighted norm)")
    ap.add_argument("--tree-baseline", action="store_true",
                    help="also screen with the target's k-d tree in scipy's default build (median splits, compact)")
    ap.add_argument("--coarse-tolerances", type=float, nargs="+", default=[],
                    help="also the coarse pass alone at these integrator tolerances against the problem's")
    ap.add_argument("--integrator-floor", action="store_true",
                    help="also the problem's integrator alone (no events, no grid), batch and scalar")
    args = ap.parse_args()
    sc = scenario_for(args.problem)
    delta = sc.problem.delta if args.delta is None else args.delta
    if args.sampler == "dm":
        if args.model is None:
            ap.error("--sampler dm needs --model CHECKPOINT")
        import trainer  # torch only for the model's samples
        from trainer.data import costates_from_features
        model = trainer.load(args.model, problem=args.problem, device="cpu")
        lam = costates_from_features(sc.problem, model.sample(args.alpha, args.samples, seed=args.seed))
    else:
        lam = draw(args.sampler, sc, args.alpha, args.samples, np.random.default_rng(args.seed))
    batch = Screener(sc)
    batch.screen(lam[:batch.problem.lanes], args.alpha, delta)          # compile outside the timing
    result, figures = timed_screen(batch, lam, args.alpha, delta)
    out = {"problem": args.problem, "alpha": args.alpha, "sampler": args.sampler, "samples": args.samples,
           "lanes": batch.problem.lanes,
           **figures, "impacts": int(result["impact"].sum())}
    if args.scalar:
        scalar_result, scalar = timed_screen(Screener(sc, lanes=1), lam, args.alpha, delta)
        out["scalar"] = scalar
        out["speedup_vs_scalar"] = round(scalar["ms_per_sample_per_core"] / figures["ms_per_sample_per_core"], 2)
        out["same_feasible_set_as_scalar"] = bool(np.array_equal(scalar_result["feasible"], result["feasible"]))
    if args.bound_baseline:
        base_result, base = timed_screen(Screener(sc, weighted_bound=False), lam, args.alpha, delta)
        out["uniform_bound"] = base
        out["speedup_vs_uniform_bound"] = round(base["ms_per_sample_per_core"] / figures["ms_per_sample_per_core"], 3)
        out["same_feasible_set_as_uniform_bound"] = bool(np.array_equal(base_result["feasible"], result["feasible"]))
    if args.tree_baseline:
        from scipy.spatial import cKDTree
        default = build_scenario(sc.problem)
        default.target.tree = cKDTree(default.target.states)
        base = Screener(default)
        base.screen(lam[:base.problem.lanes], args.alpha, delta)
        tree_result, tree = timed_screen(base, lam, args.alpha, delta)
        out["default_tree"] = tree
        out["speedup_vs_default_tree"] = round(tree["ms_per_sample_per_core"] / figures["ms_per_sample_per_core"], 3)
        out["same_feasible_set_as_default_tree"] = bool(np.array_equal(tree_result["feasible"], result["feasible"]))
    if args.coarse_tolerances:
        out["coarse_tolerances"] = coarse_tolerances(batch, lam, args.alpha, args.coarse_tolerances)
    if args.integrator_floor:
        out["integrator_floor"] = integrator_floor(batch, lam, args.alpha)
    if args.exact_check:
        t0 = time.perf_counter()
        exact = exact_feasible(args.problem, args.alpha, lam, delta)
        out.update({"exact_passed": int(exact.sum()), "exact_wall_s": round(time.perf_counter() - t0, 1),
                    "same_feasible_set": bool(np.array_equal(exact, result["feasible"]))})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
