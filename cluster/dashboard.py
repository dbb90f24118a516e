"""The progress dashboard: a read-only web page and JSON API over one store (a run's, an evaluation's or a
campaign's), on aiohttp (Ray's own dashboard server library) with plotly.js served from the plotly package, so
no asset comes from the internet. It binds 127.0.0.1 unless told otherwise, serves nothing but its routes and
reads only committed rows.

    lowthrust dashboard out/campaigns/europa_laptop.zarr [--port 8000] [--host 127.0.0.1]

API (JSON): /api/status, /api/meta, /api/levels, /api/workers, /api/training, /api/evaluation, /api/campaign,
/api/scatter?table=T[&alpha=A], /api/costates?table=T.
"""
from __future__ import annotations

import asyncio
import ipaddress
import json
import math
import socket
import sys
import threading
import time
from importlib import resources
from pathlib import Path

from aiohttp import web

from analysis import dashboard_data as panels

REFRESH_S = 2.0                  # the store is re-read at most this often, whatever the number of clients
RAY_DASHBOARD = ("127.0.0.1", 8265)


class DashboardError(ValueError):
    """Bad dashboard arguments: printed as one line by the CLI."""


def _json_safe(x):
    """NaN and inf are not JSON: None in their place."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if hasattr(x, "item"):                       # numpy scalars
        return _json_safe(x.item())
    return x


def _reply(data, status: int = 200) -> web.Response:
    return web.Response(text=json.dumps(_json_safe(data)), status=status, content_type="application/json")


class Dashboard:
    """The state behind the routes: one StoreView, refreshed at most every REFRESH_S, and cached panels."""

    def __init__(self, store: str, models: tuple[str, ...] = ()):
        self.view = panels.StoreView(store)
        self.models = models
        self.lock = threading.Lock()
        self.compute_lock = threading.Lock()
        self._cache: dict = {}
        self.old_histories: dict = {}
        self._ray: tuple[float, bool] = (0.0, False)

    def fresh(self) -> panels.StoreView:
        with self.lock:
            if time.time() - self.view.refreshed >= REFRESH_S:
                self.view.refresh()
        return self.view

    def cached(self, name: str, key, compute):
        """compute() again only when key (the committed counts it depends on) changed; one at a time, so that
        panels asked for together read a table once."""
        with self.compute_lock:
            hit = self._cache.get(name)
            if hit is None or hit[0] != key:
                hit = self._cache[name] = (key, compute())
            return hit[1]

    def evaluation(self):
        """The evaluation tables (they cost seconds: recomputed only when an evaluation table changed)."""
        view = self.fresh()
        key = tuple((p, t.committed, len(t.batches)) for p, t in view.tables.items() if "methods/" in p)
        return self.cached("evaluation", key, lambda: panels.evaluation(view))

    def campaign(self):
        view = self.fresh()
        t = view.tables.get("training")
        key = (t.committed if t else None, json.dumps(view.attrs.get("stages"), sort_keys=True, default=str))
        return self.cached("campaign", key, lambda: panels.campaign(view))

    def table_panel(self, name: str, path: str, fn, *args):
        """A panel of one table's solution rows, recomputed only when that table's committed rows changed."""
        view = self.fresh()
        return self.cached(f"{name}:{path}:{args}", view.tables[path].committed, lambda: fn(view, path, *args))

    def ray_dashboard(self) -> str | None:
        """Ray's dashboard URL when something listens there (checked every 30 s)."""
        t, up = self._ray
        if time.time() - t > 30:
            try:
                with socket.create_connection(RAY_DASHBOARD, timeout=0.2):
                    up = True
            except OSError:
                up = False
            self._ray = (time.time(), up)
        return f"http://{RAY_DASHBOARD[0]}:{RAY_DASHBOARD[1]}" if up else None


def _table(request: web.Request, dash: Dashboard) -> str:
    table = request.query.get("table")
    if table is None:
        raise web.HTTPBadRequest(text=json.dumps({"error": "query parameter 'table' is required"}),
                                 content_type="application/json")
    view = dash.fresh()
    path = "" if table == "(root)" else table
    if path not in view.tables:
        raise web.HTTPNotFound(text=json.dumps({"error": f"no table {table!r}; tables: {list(view.tables)}"}),
                               content_type="application/json")
    return path


def _only(request: web.Request, allowed: set[str]) -> None:
    unknown = sorted(set(request.query) - allowed)
    if unknown:
        raise web.HTTPBadRequest(text=json.dumps({"error": f"unknown query parameter(s): {', '.join(unknown)}"}),
                                 content_type="application/json")


def build_app(store: str, models: tuple[str, ...] = ()) -> web.Application:
    dash = Dashboard(store, models)
    page = resources.files("cluster").joinpath("dashboard_page.html").read_text()
    plotly_js = Path(__import__("plotly").__file__).parent / "package_data" / "plotly.min.js"

    async def run(fn, *args):
        return await asyncio.get_running_loop().run_in_executor(None, fn, *args)

    def route(fn, allowed=frozenset()):
        async def handler(request):
            _only(request, set(allowed))
            return _reply(await run(fn, request))
        return handler

    async def index(request):
        _only(request, set())
        return web.Response(text=page, content_type="text/html")

    async def plotly(request):
        return web.FileResponse(plotly_js, headers={"Cache-Control": "max-age=86400"})

    def scatter(request):
        path = _table(request, dash)
        alpha = request.query.get("alpha")
        if alpha is not None:
            try:
                alpha = float(alpha)
            except ValueError:
                raise web.HTTPBadRequest(text=json.dumps({"error": f"alpha must be a number, got {alpha!r}"}),
                                         content_type="application/json") from None
            if not math.isfinite(alpha):
                raise web.HTTPBadRequest(text=json.dumps({"error": f"alpha must be finite, got {alpha!r}"}),
                                         content_type="application/json")
        return dash.table_panel("scatter", path, panels.scatter, alpha)

    def meta(request):
        return {**panels.meta(dash.fresh()), "ray_dashboard": dash.ray_dashboard()}

    @web.middleware
    async def errors(request, handler):
        try:
            return await handler(request)
        except web.HTTPException:
            raise
        except Exception as exc:                 # noqa: BLE001 - a one-line JSON error, never a traceback
            return _reply({"error": f"{type(exc).__name__}: {exc}".splitlines()[0]}, 500)

    app = web.Application(middlewares=[errors])
    app.router.add_get("/", index)
    app.router.add_get("/static/plotly.min.js", plotly)
    app.router.add_get("/api/status", route(lambda r: panels.status(dash.fresh())))
    app.router.add_get("/api/meta", route(meta))
    app.router.add_get("/api/levels", route(lambda r: panels.levels(dash.fresh())))
    app.router.add_get("/api/workers", route(lambda r: panels.workers(dash.fresh())))
    app.router.add_get("/api/training", route(lambda r: panels.training(dash.fresh(), dash.models,
                                                                             dash.old_histories)))
    app.router.add_get("/api/evaluation", route(lambda r: dash.evaluation()))
    app.router.add_get("/api/campaign", route(lambda r: dash.campaign()))
    app.router.add_get("/api/scatter", route(scatter, {"table", "alpha"}))
    app.router.add_get("/api/costates", route(lambda r: dash.table_panel("costates", _table(r, dash),
                                                                         panels.costates), {"table"}))
    return app


def check_host(host: str) -> None:
    """A non-loopback host is allowed, with a warning: the page has no authentication."""
    try:
        loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        raise DashboardError(f"dashboard: --host {host!r} is not an IP address or 'localhost'") from None
    if not loopback:
        print(f"warning: the dashboard listens on {host}, beyond this machine, without authentication",
              file=sys.stderr, flush=True)


def serve(store: str, host: str = "127.0.0.1", port: int = 8000, models: tuple[str, ...] = ()) -> None:
    """Serve until interrupted."""
    check_host(host)
    print(f"dashboard of {store}: http://{host}:{port}/", file=sys.stderr, flush=True)
    try:
        web.run_app(build_app(store, models), host=host, port=port, print=None, handle_signals=True)
    except OSError as exc:
        raise DashboardError(f"dashboard: cannot listen on {host}:{port}: {exc}") from None


def serve_in_thread(store: str, host: str = "127.0.0.1", port: int = 8000,
                    models: tuple[str, ...] = ()) -> threading.Thread:
    """Serve beside a run (a daemon thread with its own event loop); returns once it listens."""
    check_host(host)
    started = threading.Event()
    failure: list[BaseException] = []

    def main():
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        runner = web.AppRunner(build_app(store, models))
        try:
            loop.run_until_complete(runner.setup())
            loop.run_until_complete(web.TCPSite(runner, host, port).start())
        except OSError as exc:
            failure.append(exc)
            started.set()
            return
        started.set()
        loop.run_forever()

    thread = threading.Thread(target=main, name="dashboard", daemon=True)
    thread.start()
    started.wait(30)
    if failure:
        raise DashboardError(f"dashboard: cannot listen on {host}:{port}: {failure[0]}")
    print(f"dashboard of {store}: http://{host}:{port}/", file=sys.stderr, flush=True)
    return thread
