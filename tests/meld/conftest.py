"""Session fixtures of the MIND MELD tests: a tiny gain dataset and models fitted on it once."""

import pytest
from meld_fixtures import TINY, gain_frame

from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.tasks.dataset import from_frame


@pytest.fixture(scope="session")
def gain_dataset():
    return from_frame(gain_frame(), "gain.csv")


@pytest.fixture(scope="session")
def tiny_model(gain_dataset):
    return MindMeld(TINY).fit(gain_dataset)


@pytest.fixture(scope="session")
def mlp_model(gain_dataset):
    """The tiny model with the mlp style coupling (TINY's own is affine_residual: ``tiny_model``)."""
    return MindMeld(TINY.replace(style_coupling="mlp")).fit(gain_dataset)
