"""Transfer between systems: CPU seconds to the first N DOP853-verified solutions of a problem at each level, from
a model trained on another problem (its costates carried through the ACT controls, workers.transfer), against ACT
from the ranges the pilot search finds (act: auto), the pilot's CPU charged to ACT.

ACT searches the problem's own path (Titan's lower path: screening at the feasibility tolerance). The carried
samples land near the target problem's feasible set but seldom in it (the feasible set is ~1e-4 thick and the
two systems differ by more than that), so they take the upper path: screened at --transfer-delta and solved
in feasible mode (the campaign's carries' solve). Both draw chunks of initial costates and search them over the
local cores (`lowthrust screen`/`search`'s process pool) until N of their solutions meet the problem's
feasibility tolerance in the DOP853 reference; the CPU of the chunk that passes N is charged pro rata up to the
sample that gave the N-th. The model's CPU is its sampling (torch, all threads) and the carry; its training on
the other problem is not charged (it exists before the new problem does). The verification itself is not
charged to either. One JSON line per level, then a summary.

    .venv/bin/python benchmarks/transfer.py --model out/campaigns/europa_laptop.zarr/models/round_2.pt \\
        --problem titan_dro --alphas 0.6 0.8 1.0
"""
from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

import numpy as np

import trainer
from cluster.local_search import find_ranges_locally, search_costates
from core.metrics import distinct_mask
from trainer.data import costates_from_features
from workers.reference import terminal_violations
from workers.samplers import draw
from workers.scenario import scenario_for
from workers.search import SolveSettings
from workers.transfer import carry_costates, check_carry


def first_solutions(problem: str, alpha: float, costates, target: int, chunk: int, max_samples: int,
                    workers: int, delta: float, solve: SolveSettings | None) -> dict:
    """Search chunks of costates(k, i) -> (lam (k, 7), CPU s of drawing them) at alpha, screened at delta and
    solved with solve (None: what screens feasible is the solution), until `target` solutions are DOP853-verified
    or max_samples are spent: {cpu_s, draw_cpu_s, samples, rows (k, 10): tau_s, tau_f, dv, lam0}."""
    scenario = scenario_for(problem)
    p = scenario.problem
    cpu = draw_cpu = 0.0
    samples, found, i = 0, [], 0
    while samples < max_samples and len(found) < target:
        lam, draw_s = costates(chunk, i)
        run = search_costates(problem, lam, alpha, delta, workers, solve, progress=None)
        rec = run.records
        good = np.flatnonzero(rec["status"] == ("converged" if solve else "screened"))
        ok = good[terminal_violations(scenario, alpha, rec["lam0"][good], rec["tau_s"][good],
                                      rec["terminal"][good]) <= p.feasibility_tolerance] if len(good) else good
        ok = ok[np.argsort(rec["sample"][ok])]
        need = target - len(found)
        share = 1.0 if len(ok) < need else (rec["sample"][ok[need - 1]] + 1) / len(lam)
        cpu += share * (run.cpu_s + draw_s)
        draw_cpu += share * draw_s
        samples += int(round(share * len(lam)))
        found += [np.concatenate([[rec["tau_s"][j], rec["tau_f"][j], rec["dv_mps"][j]], rec["lam0"][j]])
                  for j in ok[:need]]
        i += 1
    return {"cpu_s": cpu, "draw_cpu_s": draw_cpu, "samples": samples, "rows": np.array(found).reshape(-1, 10)}


def describe(parts: list[dict], target: int, extra_cpu_s: float = 0.0) -> dict:
    """The figures of a method at a level from its searches (first_solutions) and CPU spent besides them."""
    rows = np.concatenate([q["rows"] for q in parts])
    tau, dv = rows[:, 0], rows[:, 2]
    span = np.ptp(np.stack([tau, dv], 1), axis=0) if len(rows) > 1 else np.ones(2)
    distinct = int(np.sum(distinct_mask(np.stack([tau, dv], 1), np.maximum(span, 1e-12), 0.01))) if len(rows) else 0
    found = len(rows) > 0
    return {"solutions": len(rows), "reached": len(rows) >= target, "samples": sum(q["samples"] for q in parts),
            "cpu_s": round(sum(q["cpu_s"] for q in parts) + extra_cpu_s, 1),
            "draw_cpu_s": round(sum(q["draw_cpu_s"] for q in parts), 1),
            "dv_min": float(dv.min()) if found else None, "dv_median": float(np.median(dv)) if found else None,
            "tau_s": [float(tau.min()), float(tau.max())] if found else None, "distinct": distinct}


def features_of(problem, rows: np.ndarray) -> np.ndarray:
    """Model features (problem.features) of first_solutions rows."""
    cols = {"tau_s": rows[:, 0], "tau_f": rows[:, 1]}
    for j, name in enumerate(("lr1", "lr2", "lr3", "lv1", "lv2", "lv3", "lm")):
        cols[name] = rows[:, 3 + j]
    return np.stack([cols[f] for f in problem.features], axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True, help="checkpoint trained on the source problem")
    ap.add_argument("--problem", required=True, help="the problem the costates are carried to")
    ap.add_argument("--alphas", type=float, nargs="+", required=True)
    ap.add_argument("--target", type=int, default=100, help="verified solutions to reach per level and method")
    ap.add_argument("--act-chunk", type=int, default=2000)
    ap.add_argument("--model-chunk", type=int, default=500)
    ap.add_argument("--max-samples", type=int, default=200_000)
    ap.add_argument("--transfer-delta", type=float, default=5e-4, help="the carried samples' screening delta")
    ap.add_argument("--solve-time-limit", type=float, default=5.0, help="seconds per solve of a carried sample")
    ap.add_argument("--finetune-solutions", type=int, default=30,
                    help="carried solutions per level the model is fine-tuned on (0: no fine-tuning)")
    ap.add_argument("--finetune-steps", type=int, default=500)
    ap.add_argument("--finetune-max-samples", type=int, default=10_000, help="per level, of each fine-tuned model")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    model = trainer.load(args.model, device="cpu")
    source, target = scenario_for(model.meta["problem"]), scenario_for(args.problem)
    check_carry(source.problem, target.problem)
    p = target.problem
    own = (SolveSettings(p.solver_mode, p.feasibility_tolerance, p.solver_time_limit_s), p.delta) \
        if p.path == "upper" else (None, p.feasibility_tolerance)
    carried_solve = SolveSettings("feasible", p.feasibility_tolerance, args.solve_time_limit, gradient="variational",
                                  feasible_solver="levenberg_marquardt", integrator_tol=1e-10)
    # act: auto as a run over these levels finds its ranges: every level searched, the weak ones again from the
    # others' boxes; each level is charged its own pilot CPU
    ranges, _ = find_ranges_locally(args.problem, args.workers, progress=None, alphas=args.alphas)
    pilot = {lv["alpha"]: lv for lv in ranges.pilot}

    def act(alpha):
        def draw_act(k, i):
            t0 = time.process_time()
            lam = draw("act", target, alpha, k, np.random.default_rng([args.seed, i]), ranges)
            return lam, time.process_time() - t0
        return draw_act

    def from_model(m, alpha, carry: bool):
        def draw_model(k, i):
            t0 = time.process_time()
            x = m.sample(alpha, k, seed=args.seed * 1_000_003 + i)
            lam = costates_from_features(source.problem if carry else p, x)
            if carry:
                lam = carry_costates(lam, source, target, alpha)
            return lam, time.process_time() - t0
        return draw_model

    rows, first = {}, {}
    for alpha in args.alphas:
        a = first_solutions(args.problem, alpha, act(alpha), args.target, args.act_chunk, args.max_samples,
                            args.workers, own[1], own[0])
        act_row = describe([a], args.target, pilot[alpha]["cpu_s"])
        act_row |= {"pilot_cpu_s": round(pilot[alpha]["cpu_s"], 1), "pilot_feasible": pilot[alpha]["feasible"]}
        m = first_solutions(args.problem, alpha, from_model(model, alpha, True), args.target, args.model_chunk,
                            args.max_samples, args.workers, args.transfer_delta, carried_solve)
        rows[alpha] = {"problem": args.problem, "source": source.problem.id, "alpha": alpha, "target": args.target,
                       "act_auto": act_row, "transfer": describe([m], args.target)}
        print(json.dumps({"level": rows[alpha]}), flush=True)
        k = args.finetune_solutions
        share = min(1.0, k / max(len(m["rows"]), 1))      # its first k solutions, charged pro rata
        first[alpha] = {"rows": m["rows"][:k], "cpu_s": share * m["cpu_s"], "draw_cpu_s": share * m["draw_cpu_s"],
                        "samples": int(round(share * m["samples"]))}
    if args.finetune_solutions:
        # fine-tuned on the first carried solutions of every level (Titan's own units), from the source model's
        # weights and from scratch (the same data and steps): does the source model's training carry over?
        data = np.concatenate([first[a]["rows"] for a in args.alphas])
        alphas = np.concatenate([np.full(len(first[a]["rows"]), a) for a in args.alphas])
        for name, warm in (("transfer_finetuned", (args.model, args.finetune_steps)),
                           ("transfer_then_scratch", None)):
            t0 = time.process_time()
            config = model.config if warm else replace(model.config, epochs=1, min_steps=args.finetune_steps)
            tuned = trainer.fit(features_of(p, data), alphas, config, alpha_range=p.alpha_range, problem=p.id,
                                feature_names=list(p.features), progress=None, warm_start=warm)
            fit_s = time.process_time() - t0
            for alpha in args.alphas:
                rest = args.target - len(first[alpha]["rows"])
                q = first_solutions(args.problem, alpha, from_model(tuned, alpha, False), rest, args.model_chunk,
                                    args.finetune_max_samples, args.workers, own[1], own[0])
                rows[alpha][name] = describe([first[alpha], q], args.target, fit_s / len(args.alphas))
                rows[alpha][name]["fit_cpu_s"] = round(fit_s, 1)
                print(json.dumps({"alpha": alpha, name: rows[alpha][name]}), flush=True)
    for alpha, row in rows.items():
        base = row["act_auto"]["cpu_s"] if row["act_auto"]["reached"] else None
        row["cpu_ratio"] = {name: round(base / r["cpu_s"], 2) if base and r["reached"] else None
                            for name, r in row.items() if isinstance(r, dict) and name != "act_auto"}
        print(json.dumps(row), flush=True)
    print(json.dumps({"summary": {"problem": args.problem, "source": source.problem.id, "model": args.model,
                                  "cpu_ratio": {a: r["cpu_ratio"] for a, r in rows.items()}}}))


if __name__ == "__main__":
    main()
