"""MIND MELD: personalized embeddings of suboptimal teachers and the correction of their labels.

``MindMeld(config).fit(dataset)`` meta-trains on calibration participants,
``.embed(person)`` infers a new person's embedding, ``.correct(labels, w)`` maps
their labels to better ones; :mod:`mindmeld_lfd.meld.evaluate` measures how much.

The names below are imported on first use, so that a light submodule (``model_files``) can be imported
without torch.
"""

__all__ = ["Embedding", "MindMeld", "MindMeldConfig", "TrainingHistory"]


def __getattr__(name: str):
    if name in __all__:
        from mindmeld_lfd.meld import model

        return getattr(model, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
