"""Figures a person can look at: a transfer with its orbits, dv against shooting time, solutions of several
samplers side by side, and the training loss."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from core.metrics import pareto_mask
from core.records import HDR
from workers import cr3bp
from workers.propagator import CoastFlow, OptimalFlow
from workers.scenario import Scenario


def plot_transfer(scenario: Scenario, alpha: float, row: np.ndarray, path: str | Path) -> Path:
    """The transfer of one solution row: thrust arcs red, coast arcs blue, the final coast on the target in
    green, the initial and target orbits and the secondary body."""
    fig, ax = plt.subplots(figsize=(9, 7))
    draw_transfer(ax, scenario, alpha, row)
    ax.set_title(f"{scenario.problem.id}, alpha = {alpha:g}: dv = {row[HDR['dv_mps']]:.1f} m/s, "
                 f"tau_s = {row[HDR['tau_s']]:.2f} TU, tau_f = {row[HDR['tau_f']]:.2f} TU")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)   # outside: clear of the inset
    return _save(fig, path)


def draw_transfer(ax, scenario: Scenario, alpha: float, row: np.ndarray) -> None:
    """One solution row's transfer on ax (plot_transfer's picture, no title or legend); a small target orbit
    (the halo) gets a zoomed inset."""
    p = scenario.problem
    lam0 = row[HDR["lr1"]:HDR["lm"] + 1]
    tau_s, tau_f = row[HDR["tau_s"]], row[HDR["tau_f"]]
    arc = OptimalFlow(p).propagate(scenario.initial_full_state(lam0), tau_s, p.tmax(alpha))
    t = np.linspace(0.0, arc.t_end, 4000)
    y = arc(t)
    thrust = cr3bp.switching_function(y, p.c) > 0
    terminal = row[HDR["rf1"]:HDR["vf3"] + 1]
    coast = CoastFlow(p.mu).dense(terminal, tau_f)(np.linspace(0, tau_f, 400))
    if scenario.initial_orbit is not None:
        s, _ = scenario.initial_orbit.sample(600)
        ax.plot(s[:, 0], s[:, 1], "k--", lw=1, label="initial orbit")
    target, _ = scenario.target_orbit.sample(600)

    def draw(ax, labels=True):
        def lab(text):
            return text if labels else None
        if scenario.manifold is not None:
            ax.plot(scenario.target.states[:, 0], scenario.target.states[:, 1], color="0.7", lw=1,
                    label=lab("stable manifold arc"))
        ax.plot(y[:, 0], y[:, 1], color="tab:blue", lw=0.8, label=lab("coast"))
        yt = np.where(thrust[:, None], y[:, 0:2], np.nan)
        ax.plot(yt[:, 0], yt[:, 1], color="tab:red", lw=1.2, label=lab("thrust"))
        ax.plot(coast[:, 0], coast[:, 1], color="tab:green", lw=1.2, label=lab("final coast"))
        # on top: the final coast ends on the target orbit and would hide it
        ax.plot(target[:, 0], target[:, 1], "k:", lw=1.6, zorder=5, label=lab("target orbit"))

    draw(ax)
    ax.plot([1 - p.mu], [0], "o", color="tab:brown", ms=6, label=p.raw["system"]["secondary"])
    lo, hi = ax.get_xlim()
    if lo < -p.mu < hi:
        ax.plot([-p.mu], [0], "o", color="tab:cyan", ms=9, label=p.raw["system"]["primary"])
    ax.plot(*scenario.x0[0:2], "k^", label="start")
    ax.plot(*terminal[0:2], "gs", label="insertion")
    ax.set_aspect("equal")
    lo, hi = ax.get_xlim()
    span = np.ptp(target[:, :2], axis=0).max()
    if span < 0.15 * (hi - lo):                 # a small target (the halo): zoomed in an inset
        centre = target[:, :2].mean(axis=0)
        inset = ax.inset_axes([0.62, 0.62, 0.36, 0.36])
        draw(inset, labels=False)
        inset.set_xlim(centre[0] - 1.5 * span, centre[0] + 1.5 * span)
        inset.set_ylim(centre[1] - 1.5 * span, centre[1] + 1.5 * span)
        inset.set_aspect("equal")
        inset.tick_params(labelsize=6)
        inset.set_title("target orbit (zoom)", fontsize=7)
        ax.indicate_inset_zoom(inset, edgecolor="0.5")
    ax.set_xlabel("x [DU]")
    ax.set_ylabel("y [DU]")


def plot_dv_tau(rows: np.ndarray, title: str, path: str | Path) -> Path:
    tof, dv = rows[:, HDR["tau_s"]], rows[:, HDR["dv_mps"]]
    front = pareto_mask(tof, dv)
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.scatter(tof, dv, s=10, alpha=0.6, label=f"feasible ({len(rows)})")
    order = np.argsort(tof[front])
    ax.plot(tof[front][order], dv[front][order], "r.-", label="Pareto front")
    ax.set_xlabel("shooting time tau_s [TU]")
    ax.set_ylabel("dv [m/s]")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_samplers(groups: dict, title: str, path: str | Path) -> Path:
    """Solution rows (HEADER columns first) of several samplers, e.g. {"ACT": rows, "DM": rows}: dv against
    shooting time, and the initial velocity costate lambda_v0 (the part of the costate that sets the first thrust
    direction)."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for label, rows in groups.items():
        a1.scatter(rows[:, HDR["tau_s"]], rows[:, HDR["dv_mps"]], s=8, alpha=0.6, label=f"{label} ({len(rows)})")
        a2.scatter(rows[:, HDR["lv1"]], rows[:, HDR["lv2"]], s=8, alpha=0.6, label=f"{label} ({len(rows)})")
    a1.set_xlabel("shooting time tau_s [TU]")
    a1.set_ylabel("dv [m/s]")
    a2.set_xlabel("lambda_v1(0)")
    a2.set_ylabel("lambda_v2(0)")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    return _save(fig, path)


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")      # legends placed outside the axes included
    plt.close(fig)
    return path


def plot_loss(history: dict, path: str | Path) -> Path:
    """Validation loss per epoch and its 50-epoch moving average (the paper's training figure). The two losses
    weigh the noise levels differently: training draws n as the config's noise_level_power says (p > 1: mostly
    small n, where eps is hardest to predict), validation uniformly (the paper's loss) with fixed noise and the
    EMA weights, so validation can sit below training."""
    fig, ax = plt.subplots(figsize=(7, 4))
    epochs = np.arange(1, len(history["val_loss"]) + 1)
    ax.plot(epochs, history["train_loss"], color="0.6", lw=1, label="training loss (n drawn as configured)")
    ax.plot(epochs, history["val_loss"], color="tab:blue", lw=1, label="validation loss (uniform n, EMA weights)")
    ax.plot(epochs, history["val_loss_ma50"], color="tab:red", lw=2, label="50-epoch moving average")
    ax.set_xlabel("epoch")
    ax.set_ylabel("eps-prediction MSE")
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_front(scenario: Scenario, alpha: float, candidates: np.ndarray, front: np.ndarray, on_tau: np.ndarray,
               optimal: np.ndarray, marks: dict[str, int], tof: np.ndarray | None, on_tof: np.ndarray,
               path: str | Path) -> Path:
    """The front of one level (lowthrust front): on top dv against tau_s (every candidate grey, the front red,
    its polished points filled, the cheapest point, the knee and the fastest point named) and, where the final
    coast is part of the flight, against tau_s + tau_f; below, the transfers of the three named points."""
    p = scenario.problem
    fig = plt.figure(figsize=(16, 10))
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1.15])
    ax = fig.add_subplot(grid[0, :2])
    ax.scatter(candidates[:, HDR["tau_s"]], candidates[:, HDR["dv_mps"]], s=5, color="0.7",
               label=f"candidates ({len(candidates)})")
    f = np.flatnonzero(on_tau)
    ax.plot(front[f, HDR["tau_s"]], front[f, HDR["dv_mps"]], "-", color="tab:red", lw=1,
            label=f"Pareto front ({len(f)})")
    ax.scatter(front[f, HDR["tau_s"]], front[f, HDR["dv_mps"]], s=22, facecolors=np.where(
        optimal[f, None], np.array([[0.84, 0.15, 0.16, 1.0]]), np.array([[1.0, 1.0, 1.0, 1.0]])),
        edgecolors="tab:red", zorder=3, label=f"front, locally mass-optimal at its tau_s: {int(optimal[f].sum())}")
    colours = {"cheapest": "tab:green", "knee": "tab:purple", "fastest": "tab:orange"}
    for name, i in marks.items():
        ax.annotate(f"{name}: {front[i, HDR['dv_mps']]:.1f} m/s, {front[i, HDR['tau_s']]:.1f} TU",
                    (front[i, HDR["tau_s"]], front[i, HDR["dv_mps"]]), xytext=(12, 12), textcoords="offset points",
                    color=colours[name], fontsize=9, arrowprops={"arrowstyle": "->", "color": colours[name]})
    # zoomed to the front and the cheaper 95 % of the candidates (a few very costly ones would flatten it)
    dv_all = np.r_[front[f, HDR["dv_mps"]], np.percentile(candidates[:, HDR["dv_mps"]], 95) if len(candidates)
                   else []]
    lo, hi = dv_all.min(), dv_all.max()
    ax.set_ylim(lo - 0.08 * (hi - lo + 1), hi + 0.08 * (hi - lo + 1))
    ax.set_xlabel("shooting time tau_s [TU]")
    ax.set_ylabel("dv [m/s]")
    ax.set_title(f"{p.id}, alpha = {alpha:g} ({p.thrust_n(alpha):.3f} N): dv against shooting time")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    side = fig.add_subplot(grid[0, 2])
    if tof is not None:
        g = np.flatnonzero(on_tof)
        g = g[np.argsort(tof[g])]
        side.plot(tof[g], front[g, HDR["dv_mps"]], "o-", color="tab:blue", ms=4, label=f"front ({len(g)})")
        side.set_xlabel("time of flight tau_s + tau_f [TU]")
        side.set_ylabel("dv [m/s]")
        side.set_title("dv against time of flight (final coast on the manifold included)", fontsize=9)
        side.grid(alpha=0.3)
        side.legend(fontsize=8)
    else:
        m = front[f, HDR["m_f"]]
        side.plot(front[f, HDR["tau_s"]] * p.tu_s / 86400, m, "o-", color="tab:red", ms=4)
        side.set_xlabel("shooting time [days]")
        side.set_ylabel("final mass [kg]")
        side.set_title("the front's final mass", fontsize=9)
        side.grid(alpha=0.3)
    for k, (name, i) in enumerate(marks.items()):
        tax = fig.add_subplot(grid[1, k])
        draw_transfer(tax, scenario, alpha, front[i])
        tax.set_title(f"{name}: dv {front[i, HDR['dv_mps']]:.1f} m/s, tau_s {front[i, HDR['tau_s']]:.1f} TU, "
                      f"m_f {front[i, HDR['m_f']]:.0f} kg", color=colours[name], fontsize=9)
        if k == 0:
            tax.legend(fontsize=7, loc="lower left")
    return _save(fig, path)
