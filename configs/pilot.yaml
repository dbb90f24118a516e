# The pilot search behind `act: auto` (workers/pilot.py): a problem YAML's `pilot:` section overrides any key.
levels: 3                  # thrust levels searched, evenly over the problem's alpha range (ends included)
samples: 512               # ACT samples per generation
generations: 20            # generations per start, at most
elite: 0.05                # share of a generation's size the next is fitted to (the best seen so far)
smoothing: 0.7             # weight of a new fit against the distribution it replaces
min_feasible: 30           # feasible samples that end the search at a level
rate_scale: 4.0            # prior rates up to rate_scale omega (omega = |v| / r of the initial state)
rate_floor: 1.0e-3         # ... uniform in asinh(rate / (rate_floor omega)): each decade above the floor alike
s_range: [-0.9, 3.0]       # prior S0 in units of 1 / c (S0 = -1 / c would leave lambda_v = 0)
quantile: 0.1              # the range: the feasible samples' quantile to 1 - quantile, ...
pad: 0.25                  # ... widened by this share of its width each side
restarts: 2                # restarts from a widened prior at a level that found none
widen: 2.0                 # the prior's rate scale grows this much per restart
uniform_alphas: 11         # uniform: auto takes the ACT ranges' image over this many levels ...
uniform_samples: 2000      # ... of this many samples each, ...
uniform_pad: 0.1           # ... padded by this share of its width each side
