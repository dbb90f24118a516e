"""`lowthrust train`, `sample`: the diffusion model from a store, here or in a TrainerActor on Ray, and its
samples."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from core.problem import load_problem

from .commands_jobs import dashboard_beside


def cmd_train(args) -> dict:
    dashboard_beside(args, args.store, (args.out,))
    if args.address:
        summary = _train_on_ray(args)
        history = summary.pop("history")
    else:
        from trainer.data import fit_store
        model, summary = fit_store(args.store, args.config, args.out, tuple(args.samplers), args.resume, args.epochs)
        history = model.history
    if args.loss_plot:
        from analysis.plots import plot_loss
        plot_loss(history, args.loss_plot)
    return summary


def _train_on_ray(args) -> dict:
    """Fit inside a TrainerActor on the cluster at args.address (trainer.actors.fit_in_actor)."""
    import ray

    from trainer.actors import fit_in_actor
    ray.init(address=args.address)
    try:
        return fit_in_actor(args.store, args.config, args.out, args.samplers, args.epochs, args.resume, sys.stderr)
    finally:
        ray.shutdown()


def cmd_sample(args) -> dict:
    import time

    import trainer
    from trainer.data import costates_from_features

    model = trainer.load(args.model)
    problem = load_problem(model.meta["problem"])
    alpha = problem.check_alpha(args.alpha)
    target = None if args.problem is None else load_problem(args.problem)
    if target is not None:
        from workers.scenario import scenario_for
        from workers.transfer import carry_costates, check_carry
        target.check_alpha(alpha)
        check_carry(problem, target)
    steps = ... if args.steps is None else (None if args.steps == 0 else args.steps)
    t0 = time.perf_counter()
    x = model.sample(alpha, args.n, steps=steps, guidance=args.guidance, seed=args.seed, progress=sys.stderr)
    wall = time.perf_counter() - t0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    lam0 = costates_from_features(problem, x)
    if target is not None:
        lam0 = carry_costates(lam0, scenario_for(problem.id), scenario_for(args.problem), alpha)
    np.savez(out, features=x, feature_names=np.array(problem.features), alpha=alpha, lam0=lam0,
             problem=(target or problem).id)
    return {"out": str(out), "samples": args.n, "alpha": alpha, "problem": (target or problem).id,
            "wall_s": round(wall, 2)}
