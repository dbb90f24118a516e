# The default for a 2-core CPU, chosen by novel verified solutions at a level held out of a real store
# (experiments/dm_heldout.py; the measurements: docs/notes.md).
arch: mlp                      # residual MLP denoiser (trainer/mlp.py)
mlp_width: 256                 # mlp only: hidden width ...
mlp_depth: 4                   # ... and residual blocks
encoder_input_dim: 16
encoder_dims: [16, 32, 32]
class_embedding_dims: [64, 128]
time_embedding_dim: 64
diffusion_steps: 1000          # N
batch_size: 256
epochs: 60
min_steps: 6000                # optimiser steps at least
learning_rate: 3.0e-4
lr_schedule: cosine            # decay to 5 % over all optimiser steps
weight_decay: 1.0e-4
ema_decay: 0.999               # 0 disables the exponential moving average of the weights
p_uncond: 0.1                  # condition dropped with this probability in training
noise_level_power: 3.0         # training n = ceil(N u^power): 1 uniform (the paper), > 1 more small noise levels
guidance: 0.0                  # classifier-free guidance w at sampling
sample_steps: 20               # DDIM steps
eta: 0.0
projection_level: 10           # Tweedie projections z <- E[z0 | z_n = z] at this step after sampling ...
projection_steps: 10           # ... this many times (0: none)
sample_precision: auto         # bfloat16 autocast where the CPU or GPU has bf16 units, else float32
sample_temperature: 1.0        # sd of the initial noise z_N (< 1: nearer the modes, less diverse)
alpha_interpolation: linear    # between two training levels: their noise predictions mixed linearly
balance_feature: tau_s         # training rows drawn flat over each level's tau_s ...
balance_power: 1.0             # ... with weight count^-power per bin (0: as stored) ...
balance_bins: 10               # ... in this many bins
normalization_percentile: 0.1  # per-feature bounds at the 0.1 / 99.9 percentiles ...
normalization_margin: 0.05     # ... widened by 5% of their range; rows outside are dropped (and counted) ...
normalization_fence: 1.0       # ... and no farther than one 1-99 % span beyond the 1st / 99th percentiles
validation_fraction: 0.1       # 9:1 split
checkpoint_every: 10           # epochs between resumable checkpoints (and the last one) ...
checkpoint_min_s: 30           # ... and seconds at least between two
seed: 0
device: auto                   # auto: CUDA if present, else CPU
threads: 0                     # torch CPU threads; 0: the CPUs given (Ray's num_cpus in an actor, else the affinity)
thread_probe_every: 100        # epochs between probes of fewer threads (faster beside busy work); 0: never (bitwise reruns)
