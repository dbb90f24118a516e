# The paper's U-Net, narrower, for a 2-core CPU (the `small` default before the held-out experiments chose
# the MLP denoiser; kept for comparison).
arch: unet                     # unet: the paper's 1-D U-Net; mlp: trainer/mlp.py
mlp_width: 256                 # mlp only: hidden width ...
mlp_depth: 4                   # ... and residual blocks
encoder_input_dim: 16
encoder_dims: [16, 32, 32]
class_embedding_dims: [32, 32]
time_embedding_dim: 32
diffusion_steps: 1000          # N
batch_size: 1024
epochs: 60
min_steps: 900                 # at least this many optimiser steps: a small data set gets more epochs
learning_rate: 2.0e-3
lr_schedule: constant          # or cosine: decay to 5 % over all optimiser steps
weight_decay: 1.0e-4
ema_decay: 0.995               # 0 disables the exponential moving average of the weights
p_uncond: 0.1                  # condition dropped with this probability in training
noise_level_power: 1.0         # training n = ceil(N u^power): 1 uniform (the paper), > 1 favours small noise
guidance: 0.0                  # classifier-free guidance w at sampling
sample_steps: 20               # DDIM steps by default; null = DDPM
eta: 0.0
projection_level: 20           # Tweedie projections z <- E[z0 | z_n = z] at this step after sampling ...
projection_steps: 0            # ... this many times (0: none)
sample_precision: float32      # or bfloat16 (autocast while sampling)
sample_temperature: 1.0        # sd of the initial noise z_N (< 1: nearer the modes, less diverse)
alpha_interpolation: none      # the network at the unseen alpha itself; linear: Model.condition_mix
normalization_percentile: 0.1  # per-feature bounds at the 0.1 / 99.9 percentiles ...
normalization_margin: 0.05     # ... widened by 5% of their range; rows outside are dropped (and counted)
validation_fraction: 0.1       # 9:1 split
checkpoint_every: 10           # epochs between resumable checkpoints (and the last one) ...
checkpoint_min_s: 30           # ... and seconds at least between two
seed: 0
device: auto                   # auto: CUDA if present, else CPU
threads: 0                     # torch CPU threads; 0: the CPUs given (Ray's num_cpus in an actor, else the affinity)
thread_probe_every: 100        # epochs between probes of fewer threads (faster beside busy work); 0: never (bitwise reruns)
