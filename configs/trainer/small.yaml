# A denoiser that trains on a 2-core CPU in minutes (same architecture as `paper`, narrower).
encoder_input_dim: 16
encoder_dims: [16, 32, 32]
class_embedding_dims: [32, 32]
time_embedding_dim: 32
diffusion_steps: 1000          # N
batch_size: 1024
epochs: 60
learning_rate: 2.0e-3
weight_decay: 1.0e-4
ema_decay: 0.995               # 0 disables the exponential moving average of the weights
p_uncond: 0.1                  # condition dropped with this probability in training
guidance: 0.0                  # w at sampling (design.md: sweep it; w = 0 was best in the lab test)
sample_steps: 50               # DDIM steps by default; null = DDPM over all N steps
eta: 0.0
normalization_percentile: 0.1  # per-feature bounds at the 0.1 / 99.9 percentiles ...
normalization_margin: 0.05     # ... widened by 5% of their range; rows outside are dropped (and counted)
validation_fraction: 0.1       # 9:1 split
seed: 0
device: auto                   # auto: CUDA if present, else CPU
threads: 0                     # torch CPU threads; 0 leaves torch's default
