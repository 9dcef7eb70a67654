"""CPU seconds of a benchmark's own work, the processes it forked and waited for included."""

from __future__ import annotations

import os


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and of its children that have ended (e.g. MIND MELD's forked
    coupling pilot)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system
