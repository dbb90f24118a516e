# The paper's hyperparameter table.
arch: unet                     # unet: the paper's 1-D U-Net; mlp: trainer/mlp.py
mlp_width: 256                 # mlp only: hidden width ...
mlp_depth: 4                   # ... and residual blocks
encoder_input_dim: 64
encoder_dims: [256, 256, 512]
class_embedding_dims: [128, 256]
time_embedding_dim: 256
diffusion_steps: 1000
batch_size: 1024
epochs: 200
min_steps: 0                   # epochs alone decide, as the paper
learning_rate: 1.0e-3
lr_schedule: constant          # or cosine: decay to 5 % over all optimiser steps
weight_decay: 1.0e-4
ema_decay: 0.0
p_uncond: 0.1
noise_level_power: 1.0
guidance: 1.0
sample_steps: null             # DDPM over all 1000 steps, as the paper
eta: 0.0
projection_level: 20
projection_steps: 0
sample_precision: float32      # or bfloat16 (autocast while sampling)
sample_temperature: 1.0        # sd of the initial noise z_N (< 1: nearer the modes, less diverse)
alpha_interpolation: none      # the network at the unseen alpha itself (the paper); linear: Model.condition_mix
normalization_percentile: 0.1
normalization_margin: 0.05
validation_fraction: 0.1
checkpoint_every: 1            # every epoch
checkpoint_min_s: 0            # seconds at least between two (its epochs are long)
seed: 0
device: auto
threads: 0
thread_probe_every: 100        # epochs between probes of fewer threads (faster beside busy work); 0: never (bitwise reruns)
