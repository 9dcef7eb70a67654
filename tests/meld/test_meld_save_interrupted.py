"""Saving a model over another (``train --overwrite``) either replaces both files or leaves the old model as it was:
a failure while writing leaves no half-written model and no ``.partial`` file (meld/persistence.save_model)."""

import pytest
import torch
from meld_fixtures import TINY, gain_frame

from mindmeld_lfd import artifacts
from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.tasks.dataset import from_frame


def test_a_save_that_fails_leaves_the_model_there_untouched(tmp_path, monkeypatch):
    data = from_frame(gain_frame({"p001": 0.6, "p002": 1.5}, tasks=3, steps=30), "train.csv")
    first = MindMeld(TINY.replace(max_epochs=2, min_epochs=2)).fit(data)
    folder = first.save(tmp_path / "model")
    before = {name: (folder / name).read_bytes() for name in ("config.json", "weights.pt")}
    second = MindMeld(TINY.replace(max_epochs=3, min_epochs=3, seed=1)).fit(data)

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(OSError, match="No space left"):
        second.save(folder)
    assert {name: (folder / name).read_bytes() for name in before} == before
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "weights.pt"]
    monkeypatch.undo()
    second.save(folder)
    assert (folder / "config.json").read_bytes() != before["config.json"]
    assert MindMeld.load(folder).history_.epochs == second.history_.epochs
    (folder / "config.json").rename(folder / "config.json.partial")  # killed between the writes and the renames
    (folder / "weights.pt").rename(folder / "weights.pt.partial")
    assert artifacts.folder_kind(folder) == artifacts.MODEL  # so train --overwrite may replace what is left
