"""Problem definitions: the paper's tables loaded from configs/problems/*.yaml into natural units.

Conventions (documented once, used everywhere):
  * rotating CR3BP frame, natural units: primaries at (-mu, 0, 0) and (1 - mu, 0, 0);
  * spacecraft mass normalised by m0 (m0 = 1); T_max in NU acceleration T[N] / (m0 DU/TU^2);
    c = Isp g0 in NU velocity; dv = c ln(m0 / m_f) reported in m/s;
  * lambda_m(0) = -1 fixes the free scale k of the cost J = -k m_f;
  * alpha is the paper's normalised thrust, T_max = t_at_alpha0 + t_per_alpha * alpha [N].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config import ConfigError, Section, read_yaml
from .pilot_settings import PilotSettings, pilot_settings

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
PROBLEM_DIR = CONFIG_DIR / "problems"
SOLVER_GRADIENTS = ("variational", "finite_differences")     # SLSQP's Jacobian, workers/local_solve.py
FEASIBLE_SOLVERS = ("levenberg_marquardt", "slsqp")          # the feasible phase's algorithm, workers/local_solve.py
SOLVER_TOL_RANGE = (1e-16, 1e-6)                             # allowed integrator tolerances of the solves
SCREEN_DELTA_RANGE = (0.0, 1.0)                              # upper path: allowed screening tolerances delta [NU]
                                                             # (open below)
ORBIT_FAMILIES = ("dro", "lyapunov", "halo")                # periodic orbits a seed state is corrected to (workers/orbits.py)
# columns of the solution table a diffusion model may learn (configs/problems/*.yaml `model.features`)
MODEL_FEATURES = ("tau_s", "tau_f", "lr1", "lr2", "lr3", "lv1", "lv2", "lv3")
COSTATE_FEATURES = MODEL_FEATURES[2:]                        # lambda_r0, lambda_v0 among them


def known_problems() -> list[str]:
    return sorted(p.stem for p in PROBLEM_DIR.glob("*.yaml"))


@dataclass(frozen=True)
class Problem:
    id: str
    version: int
    source: str
    mu: float
    du_km: float
    tu_s: float
    radii: tuple[float, float]              # impact radii of primary and secondary [DU]
    m0_kg: float
    dry_mass: float                         # normalised by m0
    c: float                                # exhaust velocity [NU]
    alpha_range: tuple[float, float]
    t_at_alpha0_n: float
    t_per_alpha_n: float
    planar: bool
    initial_table_state: np.ndarray
    initial_orbit: dict | None              # the periodic orbit the initial state lies on (None: a fixed state):
                                            # family, table_period / table_energy where given
    target_kind: str                        # periodic_orbit | stable_manifold
    target_table_state: np.ndarray
    target_settings: dict                   # family, samples, table_period / table_energy, manifold settings
    delta: float
    feasibility_tolerance: float
    solver_time_limit_s: float
    solver_mode: str
    solver_gradient: str
    feasible_solver: str                    # the feasible phase's algorithm, workers/local_solve.py
    solver_tol: float                       # the solve's integrator tolerance, workers/local_solve.py
    solver_max_evaluations: int
    solver_stall_evaluations: int           # stall budget of the feasible phase (0: off), workers/local_solve.py
    solver_lanes: int                       # SIMD lanes of the lockstep solves' batch integrators (1: scalar)
    solver_shared_jacobians: int            # one exact initial Jacobian per this many lockstep starts (1: each its own)
    path: str
    horizon_rule: str
    horizon_value: float
    grid_dt: float
    act_box: dict | None                    # name -> (low, high); None: act: auto (the pilot's, workers/ranges.py)
    act_s_shifted: bool                     # act_box['S'] holds S0 - lambda_m0 m0 / c
    uniform_box: np.ndarray | None          # (6, 2) bounds of lambda_r, lambda_v; None: uniform: auto
    pilot: PilotSettings                    # the pilot search's settings (configs/pilot.yaml + `pilot:`)
    tol: float
    fast_math: bool
    lanes: int                              # SIMD lanes of the screening's batch integrator (1: scalar)
    features: tuple[str, ...]               # diffusion-model features (solution-table columns)
    raw: dict = field(repr=False, default_factory=dict)

    # --- units -------------------------------------------------------------------------------------------
    @property
    def vu_mps(self) -> float:
        return self.du_km * 1e3 / self.tu_s

    @property
    def au_mps2(self) -> float:
        return self.du_km * 1e3 / self.tu_s**2

    def check_alpha(self, alpha: float) -> float:
        lo, hi = self.alpha_range
        if not (isinstance(alpha, (int, float)) and math.isfinite(alpha) and lo <= alpha <= hi):
            raise ConfigError(f"{self.id}: alpha = {alpha!r} outside its range [{lo}, {hi}]")
        return float(alpha)

    def thrust_n(self, alpha: float) -> float:
        return self.t_at_alpha0_n + self.t_per_alpha_n * self.check_alpha(alpha)

    def tmax(self, alpha: float) -> float:
        """Maximum thrust acceleration at m = m0 [NU]."""
        return self.thrust_n(alpha) / (self.m0_kg * self.au_mps2)

    def tau_s_max(self, alpha: float) -> float:
        if self.horizon_rule == "fixed":
            return self.horizon_value
        return self.horizon_value / (self.thrust_n(alpha) / self.m0_kg) / self.tu_s

    def dv_mps(self, m_f) -> np.ndarray:
        return self.c * self.vu_mps * np.log(1.0 / np.asarray(m_f))


def _problem_path(name_or_path: str) -> Path:
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        return path
    candidate = PROBLEM_DIR / f"{name_or_path}.yaml"
    if not candidate.is_file():
        raise ConfigError(f"unknown problem '{name_or_path}'; known problems: {', '.join(known_problems())}")
    return candidate


def problem_of(sec: Section) -> Problem:
    """The problem a config's `problem` key names (one of the known problems, or a problem YAML's path), loaded."""
    name = sec.string("problem")
    if name.endswith((".yaml", ".yml")):
        if not Path(name).is_file():
            raise sec.fail("problem", name, "no such problem file")
        return load_problem(name)
    if name not in known_problems():
        raise sec.fail("problem", name, f"known problems: {', '.join(known_problems())} (or a problem YAML's path)")
    return load_problem(name)


def load_problem(name_or_path: str) -> Problem:
    """Load and validate a problem YAML by id (configs/problems/<id>.yaml) or by path."""
    path = _problem_path(name_or_path)
    top = read_yaml(path)
    pid = top.string("id")
    version = top.integer("version", 1)

    system = top.section("system")
    if system.has("mu"):
        mu = system.number("mu", 0.0, 0.5, lo_open=True)
    else:
        m1 = system.number("primary_mass_kg", 0.0, lo_open=True)
        m2 = system.number("secondary_mass_kg", 0.0, m1, lo_open=True)
        mu = m2 / (m1 + m2)
    du_km = system.number("distance_unit_km", 0.0, lo_open=True)
    tu_s = system.number("time_unit_s", 0.0, lo_open=True)
    system.number("mass_unit_kg", 0.0, lo_open=True)
    radii = (system.number("primary_radius_km", 0.0) / du_km, system.number("secondary_radius_km", 0.0) / du_km)

    sc = top.section("spacecraft")
    m0 = sc.number("m0_kg", 0.0, lo_open=True)
    fuel = sc.number("fuel_kg", 0.0, m0)
    dry = sc.number("dry_kg", 0.0, m0, lo_open=True)
    if abs(fuel + dry - m0) > 1e-9 * m0:
        raise sc.fail("dry_kg", dry, f"dry + fuel must equal m0_kg = {m0}")
    isp = sc.number("isp_s", 0.0, lo_open=True)
    g0 = sc.number("g0_mps2", 0.0, lo_open=True)
    c = isp * g0 / (du_km * 1e3 / tu_s)

    th = top.section("thrust")
    alpha_range = th.interval("alpha_range", 0.0, 10.0)
    t0 = th.number("t_at_alpha0_n", 0.0)
    t1 = th.number("t_per_alpha_n", 0.0, lo_open=True)
    trange = th.interval("tmax_range_n", 0.0)
    implied = (t0 + t1 * alpha_range[0], t0 + t1 * alpha_range[1])
    if not np.allclose(implied, trange, rtol=1e-9):
        raise th.fail("tmax_range_n", list(trange), f"must equal the alpha map's image {list(implied)}")

    planar = top.boolean("planar")
    init = top.section("initial")
    initial_table_state = np.array(init.vector("table_state", 6))
    init_kind = init.string("kind", ("state", "periodic_orbit"))
    initial_orbit = _orbit_settings(init, planar) if init_kind == "periodic_orbit" else None

    tg = top.section("target")
    kind = tg.string("kind", ("periodic_orbit", "stable_manifold"))
    target_state = np.array(tg.vector("table_state", 6))
    settings = {"samples": tg.integer("samples", 1000, 10_000_000), **_orbit_settings(tg, planar)}
    if kind == "stable_manifold":
        settings["tau_f_range"] = tg.interval("tau_f_range", 0.0, 1000.0)
        settings["epsilon"] = tg.number("epsilon", 0.0, 1e-2, lo_open=True)
        settings["branch"] = tg.string("branch", ("interior", "exterior"))

    search = top.section("search")
    delta = search.number("delta", 0.0, 1.0, lo_open=True)
    feas = search.number("feasibility_tolerance", 0.0, 1.0, lo_open=True)
    time_limit = search.number("solver_time_limit_s", 0.0, 3600.0, lo_open=True)
    mode = search.string("solver_mode", ("feasible", "optimal"))
    gradient = search.string("solver_gradient", SOLVER_GRADIENTS)
    feasible_solver = search.string("feasible_solver", FEASIBLE_SOLVERS)
    solver_tol = search.number("solver_tol", *SOLVER_TOL_RANGE)
    max_evaluations = search.integer("solver_max_evaluations", 1, 1_000_000)
    stall_evaluations = search.integer("solver_stall_evaluations", 0, 1_000_000)
    solver_lanes = search.integer("solver_lanes", 1, 64)
    shared_jacobians = search.integer("solver_shared_jacobians", 1, 1024)
    path_kind = search.string("path", ("lower", "upper"))
    hz = search.section("horizon")
    rule = hz.string("rule", ("dv_cap", "fixed"))
    horizon_value = (hz.number("dv_cap_mps", 0.0, 1e5, lo_open=True) if rule == "dv_cap"
                     else hz.number("tau_s_max", 0.0, 1e4, lo_open=True))
    grid_dt = search.number("grid_dt", 0.0, 1.0, lo_open=True)

    box, s_shifted = (None, False) if top.raw("act") == "auto" else _act_box(top.section("act"), planar, path)
    ubox = None if top.raw("uniform") == "auto" else _uniform_box(top.section("uniform"), path)
    pilot = pilot_settings(top.section("pilot") if top.has("pilot") else None, CONFIG_DIR)

    model = top.section("model")
    features = model.raw("features")
    if not isinstance(features, list) or not features or any(f not in MODEL_FEATURES for f in features):
        raise model.fail("features", features, f"must be a list of: {', '.join(MODEL_FEATURES)}")

    prop = top.section("propagation")
    tol = prop.number("tol", 1e-16, 1e-6)
    fast_math = prop.boolean("fast_math")
    lanes = prop.raw("lanes")
    if lanes == "auto":                       # the CPU's SIMD width in doubles (AVX-512 8, AVX2 4)
        import heyoka
        lanes = int(heyoka.recommended_simd_size())
    elif isinstance(lanes, int) and not isinstance(lanes, bool):
        lanes = prop.integer("lanes", 1, 64)
    else:
        raise prop.fail("lanes", lanes, "must be 'auto' or an integer in [1, 64]")

    return Problem(
        id=pid, version=version, source=str(path), mu=mu, du_km=du_km, tu_s=tu_s, radii=radii, m0_kg=m0,
        dry_mass=dry / m0, c=c, alpha_range=alpha_range, t_at_alpha0_n=t0, t_per_alpha_n=t1, planar=planar,
        initial_table_state=initial_table_state, initial_orbit=initial_orbit, target_kind=kind,
        target_table_state=target_state, target_settings=settings, delta=delta, feasibility_tolerance=feas,
        solver_time_limit_s=time_limit, solver_mode=mode, solver_gradient=gradient,
        feasible_solver=feasible_solver, solver_tol=solver_tol,
        solver_max_evaluations=max_evaluations, solver_stall_evaluations=stall_evaluations,
        solver_lanes=solver_lanes, solver_shared_jacobians=shared_jacobians, path=path_kind,
        horizon_rule=rule, horizon_value=horizon_value, grid_dt=grid_dt, act_box=box, act_s_shifted=s_shifted,
        uniform_box=ubox, pilot=pilot, tol=tol, fast_math=fast_math, lanes=lanes, features=tuple(features), raw=top.data,
    )


def _orbit_settings(sec: Section, planar: bool) -> dict:
    """A periodic orbit given by a seed state: its family and the period or energy the table gives."""
    family = sec.string("family", ORBIT_FAMILIES)
    if family == "halo" and planar:
        raise sec.fail("family", family, "a planar problem's orbits are planar: dro or lyapunov")
    out = {"family": family}
    if sec.has("table_period"):
        out["table_period"] = sec.number("table_period", 0.0, 1e4, lo_open=True)
    if family == "halo":
        out["table_energy"] = sec.number("table_energy")
    return out


def _act_box(act: Section, planar: bool, path) -> tuple[dict, bool]:
    box = {name: act.interval(name, -1e3, 1e3) for name in ("phi", "phi_dot", "beta", "beta_dot", "S_dot")}
    if act.has("S") == act.has("S_shifted"):
        raise ConfigError(f"{path}: key 'act' needs exactly one of 'S' (S0) or 'S_shifted' (S0 - lambda_m0 m0/c)")
    s_shifted = act.has("S_shifted")
    box["S"] = act.interval("S_shifted" if s_shifted else "S", -1e3, 1e3)
    if planar and (box["beta"] != (0.0, 0.0) or box["beta_dot"] != (0.0, 0.0)):
        raise act.fail("beta", list(box["beta"]), "a planar problem needs beta = beta_dot = [0, 0]")
    return box, s_shifted


def _uniform_box(uni: Section, path) -> np.ndarray:
    ubox = []
    for key in ("lambda_r", "lambda_v"):
        rows = uni.raw(key)
        if not isinstance(rows, list) or len(rows) != 3:
            raise uni.fail(key, rows, "must be three [low, high] pairs")
        for i, row in enumerate(rows):
            ubox.append(Section({"pair": row}, str(path), f"uniform.{key}[{i}]").interval("pair"))
    return np.array(ubox)
