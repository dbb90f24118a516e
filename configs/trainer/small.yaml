# The default for a 2-core CPU, chosen by novel verified solutions at a level held out of a real store
# (benchmarks/dm_heldout.py): the MLP denoiser (trainer/mlp.py), features and step/alpha embeddings concatenated.
arch: mlp                      # residual MLP denoiser (trainer/mlp.py)
mlp_width: 256                 # mlp only: hidden width (128: GTO 0.4 held out 4.6 vs 2.0 %, Europa 0.8 14.0 vs
                               # 15.1 %, but the whole demo loop lost at its unseen levels: docs/notes.md) ...
mlp_depth: 4                   # ... and residual blocks
encoder_input_dim: 16
encoder_dims: [16, 32, 32]
class_embedding_dims: [64, 128]
time_embedding_dim: 64
diffusion_steps: 1000          # N
batch_size: 256
epochs: 60
min_steps: 6000                # optimiser steps at least (15,000 and width 512 did no better held out)
learning_rate: 3.0e-4           # held out at alpha 0.7: 3e-4 beat 1e-3 and 1e-4
lr_schedule: cosine            # decay to 5 % over all optimiser steps
weight_decay: 1.0e-4
ema_decay: 0.999               # 0 disables the exponential moving average of the weights
p_uncond: 0.1                  # condition dropped with this probability in training
noise_level_power: 3.0         # training n = ceil(N u^power): 1 uniform (the paper); held out 3 beat 1 and 2
guidance: 0.0                  # w at sampling (design.md: sweep it; w = 0 was best in the lab test)
sample_steps: 20               # DDIM steps (held out: 20 and 50 steps alike, 100 worse; 20 is 2.5x cheaper)
eta: 0.0
projection_level: 10           # Tweedie projections z <- E[z0 | z_n = z] at this step after sampling ...
projection_steps: 10           # ... this many times (0: none); held out: 3.2 -> 5.3 % feasible
                               # (Europa); on GTO they crowd the samples, yet without them the model
                               # gave no more per core-minute (docs/notes.md; dm_projection_steps overrides K)
sample_precision: auto         # bfloat16 autocast where the CPU (AMX / AVX-512 BF16) or GPU has bf16 units, else
                               # float32: held out 5.6 vs 5.3 % at 2.8x the speed with AMX; emulated (AVX-512
                               # alone) it is 2.4x slower than float32
sample_temperature: 1.0        # sd of the initial noise z_N (< 1: nearer the modes, less diverse)
alpha_interpolation: linear    # between two training levels: their noise predictions interpolated linearly
                               # (Model.condition_mix; Europa 0.8 held out of training: 10.7 -> 16.2 % at w 0; GTO's
                               # 0.6-1.0 gap: worse); none: the network at the unseen alpha itself
balance_feature: tau_s         # rows drawn flat over each level's tau_s (10 bins, weight count^-1), not as stored:
balance_power: 1.0             # Europa's direct transfers (tau_s ~ 40 / alpha) are 75-80 % of the loop's rows and
balance_bins: 10               # convert at an unseen level ~0.05 %, the longer co-orbiting ones 20-47 %; held out
                               # (0.8): 18.6 -> 59.7 % feasible at w 0, novel distinct 546 -> 1,379 of 3,000
                               # (power 2: 1,369), val loss 0.131 -> 0.223 (trainer.train.balance_weights; GTO's
                               # features hold no tau_s: there the rows are drawn as stored)
normalization_percentile: 0.1  # per-feature bounds at the 0.1 / 99.9 percentiles ...
normalization_margin: 0.05     # ... widened by 5% of their range; rows outside are dropped (and counted)
normalization_fence: 1.0       # ... and no farther than one 1-99 % span beyond the 1st / 99th percentiles (a few
                               # far-out rows set the box otherwise: Normalizer.fit)
validation_fraction: 0.1       # 9:1 split
checkpoint_every: 10      # epochs between resumable checkpoints (and the last one)
checkpoint_min_s: 30      # ... and seconds at least between two (240 rows make one-step epochs: every 10
                          # epochs alone wrote 600 checkpoints of 21 MB in one training)
seed: 0
device: auto                   # auto: CUDA if present, else CPU
threads: 0                     # torch CPU threads; 0 leaves torch's default
