"""`lowthrust export`, `check`, `migrate`: a store's solutions as CSV, its integrity, its schema."""
from __future__ import annotations

import sys

from store.errors import StoreError


def cmd_export(args) -> dict:
    from store.export import export_csv
    return export_csv(args.store, args.csv, alpha=args.alpha, sampler=args.sampler)


def cmd_check(args) -> dict:
    """One line on stderr (clean / damaged: the first damage / unusable), the findings as JSON on stdout; the
    exit status is the finding's (raised as CheckResult)."""
    from store.check import check_store, repair_store
    from store.lease import Held

    result = check_store(args.store)
    print(result.summary(), file=sys.stderr)
    status = {0: "clean", 1: "damaged", 2: "unusable"}
    out = {"store": args.store, "status": status[result.exit_code],
           "groups": {g.name: {"committed": {"solutions": g.committed[0], "batches": g.committed[1]},
                               "intact": {"solutions": g.intact[0], "batches": g.intact[1]},
                               "damage": [str(d) for d in g.damage]} for g in result.groups}}
    if result.unusable:
        out["unusable"] = result.unusable
    if args.repair and result.exit_code == 1:
        with Held(args.store, wait_s=args.wait_for_lease):
            out["repaired"] = repair_store(args.store, result)
        for line in out["repaired"]:
            print(f"repaired {line}", file=sys.stderr)
        after = check_store(args.store)
        print(after.summary(), file=sys.stderr)
        out["status_after_repair"] = status[after.exit_code]
        raise CheckResult(out, after.exit_code)
    raise CheckResult(out, result.exit_code)


def cmd_migrate(args) -> dict:
    from store.check import check_store
    from store.lease import Held
    from store.migrate import migrate_store

    with Held(args.store, wait_s=args.wait_for_lease):
        lines = migrate_store(args.store)
    for line in lines:
        print(f"migrated {line}", file=sys.stderr)
    after = check_store(args.store)
    print(after.summary(), file=sys.stderr)
    if after.exit_code:
        raise StoreError(after.summary())
    return {"store": args.store, "migrated": lines, "status": "clean"}


class CheckResult(Exception):
    def __init__(self, summary: dict, code: int):
        self.summary, self.code = summary, code
