"""The progress dashboard on real parts: a store written by a real run on local Ray while the server watches it
(the API's counts equal the store's committed rows and rise as the run proceeds), a real headless browser
(Debian's chromium) that loads the page, waits for every panel and saves a screenshot, the security rules
(loopback by default, nothing outside the routes, malformed queries 400 with a JSON error, never a traceback),
the `lowthrust dashboard` command with Ray's token auth in the environment, and the progress lines."""
import io
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from dataclasses import replace

import numpy as np
import pytest

from cluster.dashboard import check_host, serve_in_thread
from cluster.pipeline import run_pipeline
from cluster.run_config import load_run_config
from core.progress import report
from core.records import BAT
from store.zarr_store import SolutionStore
from tests.cluster.synthetic_store import make_store


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(port, path):
    """(status, body as JSON or text) of GET path; the body of an error reply too."""
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=30) as r:
            status, body, kind = r.status, r.read().decode(), r.headers.get("Content-Type", "")
    except urllib.error.HTTPError as e:
        status, body, kind = e.code, e.read().decode(), e.headers.get("Content-Type", "")
    return status, json.loads(body) if "json" in kind else body


@pytest.fixture(scope="module")
def watched_run(ray_local, tmp_path_factory):
    """A dashboard watching a store while a real run writes it: the /api/status counts seen during the run."""
    d = tmp_path_factory.mktemp("dashboard")
    cfg = replace(load_run_config("configs/runs/smoke.yaml", str(d / "run.zarr")), solutions_per_level=4,
                  batch_size=300, max_inflight=2)
    port = _free_port()
    serve_in_thread(cfg.store, port=port)
    seen = []
    done = threading.Event()

    def watch():
        while not done.is_set():
            seen.append(_get(port, "/api/status")[1])
            time.sleep(0.5)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    run_pipeline(cfg, progress=None)
    time.sleep(2.5)                      # one refresh period after the last commit
    done.set()
    watcher.join()
    return cfg, port, seen


def test_api_counts_equal_committed_rows_and_rise_during_the_run(watched_run):
    cfg, port, seen = watched_run
    store = SolutionStore.open(cfg.store)
    rows, batches = store.solutions(), store.batches()
    status = _get(port, "/api/status")[1]
    assert status["solutions"] == len(rows) and status["batches"] == len(batches)
    counts = [s["batches"] for s in seen]
    assert len(set(counts)) >= 3, counts                       # watched it grow, batch after batch
    assert counts == sorted(counts)
    levels = {(r["alpha"], r["sampler"]): r for r in _get(port, "/api/levels")[1]}
    for a in cfg.alphas:
        sel = batches[np.isclose(batches[:, BAT["alpha"]], a)]
        lv = levels[(a, "act")]
        assert lv["samples"] == int(sel[:, BAT["samples"]].sum())
        assert lv["batches"] == len(sel)
        assert lv["solutions"] == int(np.isclose(rows[:, 0], a).sum()) >= cfg.solutions_per_level
        assert lv["target"] == cfg.solutions_per_level and lv["progress"] == 1.0
        assert lv["per_core_min"] == pytest.approx(lv["solutions"] / (sel[:, BAT["cpu_s"]].sum() / 60))
    workers = _get(port, "/api/workers")[1]
    assert sum(w["batches"] for w in workers) == len(batches)
    scatter = _get(port, "/api/scatter?table=(root)")[1]
    assert sum(v["n"] for v in scatter.values()) == len(rows)
    assert _get(port, f"/api/scatter?table=(root)&alpha={cfg.alphas[0]}")[1].keys() == {f"{cfg.alphas[0]:g}"}
    costates = _get(port, "/api/costates?table=(root)")[1]
    assert costates["n"] == len(rows) and len(costates["pc1"]) == len(rows)
    meta = _get(port, "/api/meta")[1]
    assert meta["problem"] == "europa_dro" and meta["kind"] == "run" and meta["runs"][0]["sampler"] == "act"
    assert _get(port, "/api/campaign")[1] is None and _get(port, "/api/evaluation")[1] is None


@pytest.mark.parametrize("path,code", [
    ("/api/scatter", 400),                                   # table missing
    ("/api/scatter?table=../../etc", 404),
    ("/api/scatter?table=(root)&alpha=nan", 400),
    ("/api/scatter?table=(root)&alpha=1e", 400),
    ("/api/costates?table=(root)&x=1", 400),
    ("/api/status?table=(root)", 400),
    ("/api/nothing", 404),
    ("/static/../../../../etc/passwd", 404),
    ("/static/%2e%2e/%2e%2e/etc/passwd", 404),
    ("/%2e%2e/%2e%2e/etc/passwd", 404),
    ("/static/plotly.min.js/../../../pyproject.toml", 404),
])
def test_nothing_outside_the_routes_and_malformed_queries_are_refused(watched_run, path, code):
    _, port, _ = watched_run
    status, body = _get(port, path)
    assert status == code, body
    assert "Traceback" not in str(body) and "root:" not in str(body)
    if path.startswith("/api/") and code == 400:
        assert isinstance(body, dict) and body["error"]


def test_page_and_its_plot_library_are_served_locally(watched_run):
    _, port, _ = watched_run
    status, page = _get(port, "/")
    assert status == 200 and 'src="/static/plotly.min.js"' in page and "http" not in page.split("<script")[1][:80]
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/static/plotly.min.js", timeout=30) as r:
        assert r.status == 200 and len(r.read()) > 1_000_000


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed (make test "
                                                               "installs it)")
def test_headless_browser_draws_every_panel_with_the_stores_numbers(watched_run, tmp_path):
    cfg, port, _ = watched_run
    url = f"http://127.0.0.1:{port}/"
    common = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--window-size=1400,2000",
              "--virtual-time-budget=20000", f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([*common, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    for panel in ("meta", "levels", "workers", "training", "evaluation", "campaign", "scatter", "costates"):
        tag = re.search(f'<div id="{panel}"[^>]*>', dom)
        assert tag and 'data-ready="1"' in tag.group(0), (panel, tag and tag.group(0))
    rows = SolutionStore.open(cfg.store).solutions()
    levels = dom[dom.index('<div id="levels"'):dom.index('<div id="workers"')]
    for a in cfg.alphas:                                    # the levels table shows the store's counts
        row = re.search(f'<td class="">{a:.3f}</td>.*?</tr>', levels).group(0)
        assert f'<td class="">{int(np.isclose(rows[:, 0], a).sum())}</td>' in row, row
    assert dom.count("class=\"main-svg\"") >= 3              # plotly drew the loss, scatter and PCA plots
    shot = tmp_path / "dashboard.png"
    subprocess.run([*common, f"--screenshot={shot}", url], capture_output=True, timeout=120)
    assert shot.stat().st_size > 50_000
    out = os.environ.get("LOWTHRUST_SCREENSHOT")
    if out:                                                 # keep it for a person to look at
        shutil.copy(shot, out)


def test_cli_dashboard_binds_loopback_by_default_and_works_with_ray_token_auth(watched_run, tmp_path):
    cfg, _, _ = watched_run
    port = _free_port()
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": "a" * 32}
    proc = subprocess.Popen([sys.executable, "-m", "cluster.cli", "dashboard", cfg.store, "--port", str(port)],
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                status, body = _get(port, "/api/status")
                break
            except (urllib.error.URLError, ConnectionError):
                time.sleep(0.3)
        assert status == 200 and body["solutions"] == SolutionStore.open(cfg.store).committed().solutions
        conns = subprocess.run(["ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True).stdout
        if conns:                                           # listening on loopback only
            assert all(" 127.0.0.1:" in line for line in conns.strip().splitlines()), conns
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    res = subprocess.run([sys.executable, "-m", "cluster.cli", "dashboard", cfg.store, "--port", "99999"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "port must be in 1..65535" in res.stderr and "Traceback" not in res.stderr


def test_a_store_at_an_fsspec_url_is_served():
    url = "memory://dashboard-test/run.zarr"
    make_store(url)
    port = _free_port()
    serve_in_thread(url, port=port)
    status = _get(port, "/api/status")[1]
    assert status["solutions"] == 400 and status["batches"] == 2 and status["error"] is None
    assert {k: v["n"] for k, v in _get(port, "/api/scatter?table=(root)")[1].items()} == {"0.5": 200, "1": 200}


def test_a_damaged_store_is_named_in_one_line_not_a_traceback(tmp_path):
    """The dashboard, like every reader, reports a corrupt chunk as the store's one-line damage message."""
    url = str(tmp_path / "damaged.zarr")
    make_store(url)
    chunk = tmp_path / "damaged.zarr" / "solutions" / "lr1" / "c" / "0"
    chunk.write_bytes(chunk.read_bytes()[:10])
    port = _free_port()
    serve_in_thread(url, port=port)
    assert _get(port, "/api/status")[1]["batches"] == 2             # the batches table is intact
    code, body = _get(port, "/api/scatter?table=(root)")            # the plots read the solutions
    assert code >= 400 and "Traceback" not in json.dumps(body)
    assert "damaged: solutions/lr1: chunk c/0 (rows 0-399) unreadable" in body["error"], body


def test_non_loopback_host_warns_and_a_bad_host_is_refused(capsys):
    check_host("127.0.0.1")
    check_host("::1")
    assert capsys.readouterr().err == ""
    check_host("0.0.0.0")
    assert "beyond this machine" in capsys.readouterr().err
    with pytest.raises(ValueError, match="not an IP address"):
        check_host("example.org")


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_is_a_bar_on_a_terminal_and_plain_lines_elsewhere():
    tty, log = _Tty(), io.StringIO()
    for k in range(1, 5):
        report(tty, "screen", k * 250, 1000, f"samples {k * 250}/1000", " samples")
        report(log, "screen", k * 250, 1000, f"samples {k * 250}/1000", " samples")
        time.sleep(0.01)
    assert tty.getvalue().count("\r") == 4 and "[######" in tty.getvalue() and tty.getvalue().endswith("\n")
    assert "100% 1000/1000 samples" in tty.getvalue()
    lines = log.getvalue().splitlines()          # within 2 s: the first update and the last
    assert len(lines) == 2 and "\r" not in log.getvalue() and "\x1b" not in log.getvalue()
    assert lines[0].startswith("samples 250/1000") and "screen: 25%, ETA" in lines[0]
    assert lines[-1].endswith("[screen: 100%, ETA 0 s]")
