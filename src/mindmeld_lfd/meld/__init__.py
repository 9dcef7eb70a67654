"""MIND MELD: personalized embeddings of suboptimal teachers and the correction of their labels.

``MindMeld(config).fit(dataset)`` meta-trains on calibration participants,
``.embed(person)`` infers a new person's embedding, ``.correct(labels, w)`` maps
their labels to better ones; :mod:`mindmeld_lfd.meld.evaluate` measures how much.
"""

from mindmeld_lfd.meld.model import Embedding, MindMeld, MindMeldConfig, TrainingHistory

__all__ = ["Embedding", "MindMeld", "MindMeldConfig", "TrainingHistory"]
