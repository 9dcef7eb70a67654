"""mindmeld_lfd.provenance: the versions an artifact was made with, and what changed since."""

import numpy as np
import scipy
import torch

from mindmeld_lfd import __version__
from mindmeld_lfd.provenance import NOT_INSTALLED, software_versions, version_changes, versions_line


def test_the_versions_are_those_of_the_running_libraries():
    versions = software_versions()
    assert versions["numpy"] == np.__version__ and versions["scipy"] == scipy.__version__
    assert versions["torch"] == torch.__version__ and versions["mindmeld-lfd"] == __version__
    assert NOT_INSTALLED not in versions.values()  # every recorded library is a dependency
    assert versions_line(versions) == (
        f"numpy {np.__version__}, scipy {scipy.__version__}, torch {torch.__version__}, pandas {versions['pandas']}"
    )


def test_changes_name_each_library_that_moved_and_ignore_entries_recorded_later():
    recorded = {"numpy": "2.4.6", "torch": "2.13.0", "scipy": "1.17.1"}
    current = {"numpy": "2.5.0", "torch": "2.13.0", "scipy": "1.17.1", "pingouin": "0.7.0"}
    assert version_changes(recorded, current) == ["numpy 2.4.6 -> 2.5.0"]
    assert version_changes(recorded, recorded) == []
    assert version_changes(None, current) == []  # nothing recorded: an artifact from before versions were kept
