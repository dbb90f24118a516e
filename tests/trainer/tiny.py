"""The tiny trainer config the model tests train with (overrides on `small`)."""
TINY = {"encoder_input_dim": 8, "encoder_dims": [8, 8, 16], "class_embedding_dims": [8, 8],
        "time_embedding_dim": 8, "diffusion_steps": 50, "epochs": 2, "min_steps": 0, "batch_size": 256,
        "sample_steps": 10}
