"""The pilot search's settings (configs/pilot.yaml, overridden key by key by a problem's `pilot:` section)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from .config import ConfigError, Section, read_yaml

PILOT_DEFAULTS = "pilot.yaml"


@dataclass(frozen=True)
class PilotSettings:
    levels: int               # thrust levels searched, evenly over the alpha range
    samples: int              # per generation
    generations: int          # at most, per start
    elite: float              # share of a generation the next is fitted to
    smoothing: float          # weight of the new fit against the old distribution
    min_feasible: int         # feasible samples that end the search at a level
    rate_scale: float         # prior rates: +-rate_scale omega (phi_dot, beta_dot) and omega / c (S_dot)
    rate_floor: float         # ... uniform in asinh(rate / (rate_floor omega)) (or omega / c)
    s_range: tuple[float, float]   # prior S0, in units of 1 / c
    quantile: float           # the box of the feasible samples: from this quantile to 1 - quantile, ...
    pad: float                # ... widened by this share of its width each side
    restarts: int             # widened restarts before a level is given up
    widen: float              # prior rate scale factor per restart
    uniform_alphas: int       # uniform: auto, the ACT ranges' image over this many levels, ...
    uniform_samples: int      # ... this many samples each, ...
    uniform_pad: float        # ... padded by this share of its width


def _read(sec: Section, key: str):
    """One key, validated (range per key)."""
    readers = {
        "levels": lambda: sec.integer(key, 1, 21),
        "samples": lambda: sec.integer(key, 16, 1_000_000),
        "generations": lambda: sec.integer(key, 1, 1000),
        "elite": lambda: sec.number(key, 0.0, 0.5, lo_open=True),
        "smoothing": lambda: sec.number(key, 0.0, 1.0, lo_open=True),
        "min_feasible": lambda: sec.integer(key, 2, 1_000_000),
        "rate_scale": lambda: sec.number(key, 0.0, 1e3, lo_open=True),
        "rate_floor": lambda: sec.number(key, 0.0, 1.0, lo_open=True),
        "s_range": lambda: sec.interval(key, -0.999, 1e3),
        "quantile": lambda: sec.number(key, 0.0, 0.49),
        "pad": lambda: sec.number(key, 0.0, 10.0),
        "restarts": lambda: sec.integer(key, 0, 100),
        "widen": lambda: sec.number(key, 1.0, 100.0),
        "uniform_alphas": lambda: sec.integer(key, 1, 1000),
        "uniform_samples": lambda: sec.integer(key, 1, 1_000_000),
        "uniform_pad": lambda: sec.number(key, 0.0, 10.0),
    }
    return readers[key]()


def pilot_settings(overrides: Section | None, config_dir) -> PilotSettings:
    """The defaults of configs/pilot.yaml with a problem's `pilot:` keys over them, each validated."""
    defaults = read_yaml(config_dir / PILOT_DEFAULTS)
    names = [f.name for f in fields(PilotSettings)]
    for sec in (defaults, overrides):
        if sec is None:
            continue
        unknown = sorted(set(sec.data) - set(names))
        if unknown:
            raise ConfigError(f"{sec.source}: unknown key '{sec._key(unknown[0])}' (known: {', '.join(names)})")
    values = {}
    for name in names:
        sec = overrides if overrides is not None and overrides.has(name) else defaults
        values[name] = _read(sec, name)
    return PilotSettings(**values)
