"""Trainer configs: the paper's table, and bad configs refused with file, key and range."""

import pytest

import trainer
from core.config import ConfigError


def test_paper_config_matches_the_table():
    cfg = trainer.load_config("paper")
    assert (cfg.encoder_input_dim, cfg.encoder_dims, cfg.class_embedding_dims, cfg.time_embedding_dim) == (
        64, (256, 256, 512), (128, 256), 256)
    assert (cfg.diffusion_steps, cfg.batch_size, cfg.epochs, cfg.guidance, cfg.p_uncond) == (1000, 1024, 200,
                                                                                          1.0, 0.1)


def test_bad_trainer_config():
    with pytest.raises(ConfigError, match="known configs: paper, small, unet_small"):
        trainer.load_config("huge")
    with pytest.raises(ConfigError, match="key 'epochs' = 0"):
        trainer.load_config({"epochs": 0})
    with pytest.raises(ConfigError, match="unknown key"):
        trainer.load_config({"epoch": 3})


def test_projection_level_beyond_the_schedule_is_refused():
    with pytest.raises(ConfigError, match="projection_level.*at most diffusion_steps"):
        trainer.load_config({"projection_level": 2000})
