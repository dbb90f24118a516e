import numpy as np
import pytest

import trainer
from tests.trainer.tiny import TINY


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    rng = np.random.default_rng(0)
    alphas = np.repeat([0.2, 0.6, 1.0], 300)
    feats = np.c_[alphas[:, None] * np.ones((900, 3)) + 0.05 * rng.normal(size=(900, 3)), rng.normal(size=(900, 3))]
    ckpt = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    model = trainer.fit(feats, alphas, TINY, alpha_range=(0.1, 1.0), problem="europa_dro",
                        feature_names=list("abcdef"), checkpoint=ckpt, progress=None)
    return model, ckpt, feats
