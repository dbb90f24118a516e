"""`lowthrust generate`, `evaluate`, `campaign`, `report`, `dashboard`, `front`: the jobs on Ray and what reads
their stores."""
from __future__ import annotations


def dashboard_beside(args, store: str, models: tuple[str, ...] = ()) -> None:
    if args.dashboard:
        from cluster.dashboard import serve_in_thread
        serve_in_thread(store, args.dashboard_host, args.dashboard, models)


def cmd_generate(args) -> dict:
    from cluster.job import prepare, store_session
    from cluster.pipeline import run_pipeline
    cfg = prepare(args.config, args.store)
    with store_session(cfg.store, args.address, cfg.workers, args.wait_for_lease, ray_dashboard=True):
        dashboard_beside(args, cfg.store)
        return run_pipeline(cfg)


def cmd_evaluate(args) -> dict:
    from cluster.evaluation import evaluate
    from cluster.evaluation_config import load_evaluation_config
    dashboard_beside(args, args.store or load_evaluation_config(args.config).store)
    return evaluate(args.config, args.store, args.address, not args.no_report, wait_s=args.wait_for_lease)


def cmd_campaign(args) -> dict:
    from cluster.campaign import campaign
    from cluster.campaign_config import load_campaign_config
    dashboard_beside(args, args.store or load_campaign_config(args.config).store)
    return campaign(args.config, args.store, args.address, wait_s=args.wait_for_lease)


def cmd_dashboard(args) -> dict:
    from cluster.dashboard import serve
    serve(args.store, args.host, args.port, tuple(args.model))
    return {"store": args.store}


def cmd_report(args) -> dict:
    from analysis.report import write_report
    return {"report": str(write_report(args.store, args.out))}


def cmd_front(args) -> dict:
    from cluster.front import front
    from cluster.front_config import resolve_inputs
    return front(resolve_inputs(args.store, args.model, args.alpha, args.budget, args.config, args.out))
