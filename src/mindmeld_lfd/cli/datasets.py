"""Reading a lab's calibration dataset at the command line: the exchange-format reader, then the unit and sign
checks of :mod:`mindmeld_lfd.tasks.checks` printed on stderr (warnings; the command goes on)."""

from __future__ import annotations

import sys


def read_checked(path, training: bool = False, half_width: int | None = None):
    """The :class:`~mindmeld_lfd.tasks.dataset.CalibrationDataset` in ``path``, after printing one
    ``mindmeld-lfd: warning:`` line per suspicious column (and, with ``training``, the training notes)."""
    from mindmeld_lfd.tasks.checks import training_notes, unit_warnings
    from mindmeld_lfd.tasks.dataset import read_dataset

    dataset = read_dataset(path)
    for message in unit_warnings(dataset):
        print(f"mindmeld-lfd: warning: {message}", file=sys.stderr)
    for message in training_notes(dataset, half_width) if training else ():
        print(f"mindmeld-lfd: note: {message}", file=sys.stderr)
    return dataset
