"""The original MIND MELD toy model (the authors' code) as a peer, run as a separate process.

The peer's folder (``../shared/peers/mindmeld_original`` beside the repository by default) holds the
authors' model and ``run_toy.py``, which trains it as their ``train_synthetic.py`` does and prints one JSON
line per epoch (epoch, training seconds so far, test MAE reduction, PERCENT Better). Nothing of it is
imported here: it runs under the same Python (``sys.executable``) as a subprocess, and this module reads its
lines and the process's CPU time at each line (``/proc/PID/stat``), so a ratio of the two implementations can
be taken in one run on one machine.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PEER = ROOT.parent / "shared" / "peers" / "mindmeld_original"
FULL_RUN = Path(__file__).resolve().parent / "meld_original_full.json"
"""Where ``--full-peer`` keeps the full run's figures (epochs to the target), read by ``--toy``."""
TARGET = 0.964


@dataclass(frozen=True)
class PeerEpoch:
    """One JSON line of ``run_toy.py`` plus what this side measured when it arrived."""

    epoch: int
    seconds: float
    """The peer's own training time so far (wall, its evaluation excluded)."""
    mae_reduction: float
    percent_better: float
    wall: float
    """Wall seconds since the process started, when the line arrived."""
    cpu: float | None
    """CPU seconds (user + system) of the process when the line arrived; None where /proc is unreadable."""


class PeerMissing(SystemExit):
    """The peer's folder, its runner or its data is not where it should be."""


def peer_script(directory: Path) -> Path:
    """``run_toy.py`` in ``directory``, after checking that it and the toy data it reads exist."""
    directory = Path(directory)
    script = directory / "run_toy.py"
    data = directory.parent.parent / "data" / "toy_mindmeld" / "toy_mindmeld.npz"
    if not directory.is_dir():
        raise PeerMissing(
            f"bench_meld: the original MIND MELD peer folder {directory} does not exist; give its folder with "
            f"--peer DIR (it holds run_toy.py and MeLD_model.py; default {DEFAULT_PEER})"
        )
    if not script.is_file():
        raise PeerMissing(f"bench_meld: {directory} has no run_toy.py; --peer must name the original's folder")
    if not data.is_file():
        raise PeerMissing(f"bench_meld: the peer reads {data}, which does not exist")
    return script


def _cpu_seconds(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def run_peer(
    directory: Path, epochs: int, threads: int, target: float | None = None, seed: int = 0, log: Path | None = None
) -> list[PeerEpoch]:
    """Train the original for ``epochs`` epochs (or until ``target``) with ``threads`` torch threads."""
    script = peer_script(directory)
    command = [sys.executable, str(script), "--epochs", str(epochs), "--threads", str(threads), "--seed", str(seed)]
    if target is not None:
        command += ["--target", str(target)]
    started = time.perf_counter()
    lines: list[PeerEpoch] = []
    out = open(log, "w", encoding="utf-8") if log else None  # noqa: SIM115 (closed below)
    try:
        with subprocess.Popen(
            command, cwd=script.parent, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        ) as p:
            for raw in p.stdout:
                if out:
                    out.write(raw)
                    out.flush()
                row = json.loads(raw)
                lines.append(
                    PeerEpoch(
                        int(row["epoch"]),
                        float(row["seconds"]),
                        float(row["mae_reduction"]),
                        float(row["percent_better"]),
                        time.perf_counter() - started,
                        _cpu_seconds(p.pid),
                    )
                )
            error = p.stderr.read()
    finally:
        if out:
            out.close()
    if p.returncode != 0 or not lines:
        raise SystemExit(f"bench_meld: the peer ({' '.join(command)}) failed (status {p.returncode}): {error[-500:]}")
    return lines


def read_log(path: Path) -> list[PeerEpoch]:
    """The epochs of a ``run_toy.py`` output saved to a file (no wall or CPU times)."""
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    return [
        PeerEpoch(int(r["epoch"]), float(r["seconds"]), float(r["mae_reduction"]), float(r["percent_better"]), 0, None)
        for r in rows
    ]


@dataclass(frozen=True)
class PeerPace:
    """The peer's cost per training epoch, measured now: median over the epochs of one or more short runs."""

    seconds: float
    """Training wall seconds per epoch (the peer's own clock)."""
    cpu: float | None
    """CPU seconds per training epoch: each epoch's CPU (from the second line on, so start-up is left out)
    times the share of that interval the peer spent training rather than evaluating."""
    epochs: int


def pace(runs: list[list[PeerEpoch]]) -> PeerPace:
    seconds, cpu = [], []
    for lines in runs:
        previous = None
        for line in lines:
            seconds.append(line.seconds - (previous.seconds if previous else 0.0))
            if previous and line.cpu is not None and previous.cpu is not None and line.wall > previous.wall:
                share = (line.seconds - previous.seconds) / (line.wall - previous.wall)
                cpu.append((line.cpu - previous.cpu) * min(1.0, share))
            previous = line
    return PeerPace(statistics.median(seconds), statistics.median(cpu) if cpu else None, len(seconds))


@dataclass(frozen=True)
class FullRun:
    """The original trained to the target once (``--full-peer``): how many epochs it needed."""

    date: str
    threads: int
    seed: int
    target: float
    epochs_to_target: int | None
    """First epoch with test MAE reduction >= target (None: not reached within the run)."""
    epochs_run: int
    """Epochs the run had made when it was recorded (a lower bound of the epochs to target when not reached)."""
    seconds_to_target: float
    """The peer's training time up to that epoch (not reached: up to its best epoch), on that day's machine."""
    final_mae_reduction: float
    load_average: tuple[float, float, float] | None
    source: str


def full_run(lines: list[PeerEpoch], threads: int, seed: int, target: float, source: str, load=None) -> FullRun:
    reached = next((line for line in lines if line.mae_reduction >= target), None)
    last = reached or max(lines, key=lambda line: line.mae_reduction)  # not reached: its best so far
    return FullRun(
        dt.date.today().isoformat(),
        threads,
        seed,
        target,
        reached.epoch if reached else None,
        lines[-1].epoch,
        last.seconds,
        last.mae_reduction,
        tuple(round(v, 2) for v in load) if load else None,
        source,
    )


def save_full_run(run: FullRun, path: Path = FULL_RUN) -> None:
    path.write_text(json.dumps(asdict(run), indent=1) + "\n")


def load_full_run(path: Path = FULL_RUN) -> FullRun:
    if not path.is_file():
        raise SystemExit(
            f"bench_meld: {path} is missing: run `python -m bench.bench_meld --full-peer` once (about 20 minutes "
            "on an idle machine) to measure how many epochs the original needs"
        )
    data = json.loads(path.read_text())
    data["load_average"] = tuple(data["load_average"]) if data.get("load_average") else None
    return FullRun(**data)
