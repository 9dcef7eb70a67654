"""The demo pipeline behind ``make demo``: every layer once, end to end, on simulated people.

1. ``sim``: a scripted car drives a calibration scene (top-down view, front
   camera strip, trajectory plot).
2. ``tasks``: the 16 Wizard-of-Oz calibration rollouts with their optimal labels.
3. ``teachers``: 76 calibration and 42 test synthetic teachers (known styles) label them.
4. ``style``: DTW measures of each teacher against the truth.
5. ``meld``: MIND MELD is meta-trained on the calibration teachers (practice
   tasks left out), the test teachers are embedded from the first half of their
   tasks, and labels are corrected and scored on the other half.
6. ``study``: a small simulated MIND MELD study (:mod:`mindmeld_lfd.study.demo_study`): a few test
   participants x BC / DAgger / MIND MELD-DAgger for a few iterations; P(goal) and final distance
   per iteration per condition.
7. ``runs/demo/report.md`` with the figures and the numbers, and ``config.json``.

Everything here is simulated: the "people" are synthetic teachers whose styles
are drawn from documented distributions (:mod:`mindmeld_lfd.teachers.style_model`).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study.demo_study import DemoStudy


@dataclass(frozen=True)
class DemoConfig:
    """What ``mindmeld-lfd demo`` runs. ``quick`` is the short first look (16 + 8 teachers, 25 epochs)."""

    seed: int = 0
    calibration_participants: int = 76
    test_participants: int = 42
    max_epochs: int | None = None
    """MIND MELD training epochs; None = the model's default (early stopping decides)."""
    scene: str = "calibration_2"
    """Scene of the scripted drive."""
    quick: bool = False
    study: DemoStudy | None = DemoStudy()
    """The small simulated MIND MELD study (None: left out)."""

    @classmethod
    def quick_config(cls, seed: int = 0) -> DemoConfig:
        return cls(
            seed=seed,
            calibration_participants=16,
            test_participants=8,
            max_epochs=25,
            quick=True,
            study=DemoStudy(test_participants=3, iterations=2),
        )

    def __post_init__(self) -> None:
        if self.calibration_participants < 4:
            raise ConfigError(f"calibration_participants must be >= 4, got {self.calibration_participants}")
        if self.test_participants < 1:
            raise ConfigError(f"test_participants must be >= 1, got {self.test_participants}")


def _say(message: str) -> None:
    print(message, flush=True)


def _scripted_drive(config: DemoConfig, out: Path) -> dict:
    """Layer 1: a scripted car through one scene; writes three PNGs."""
    from mindmeld_lfd.figures import pyplot, save_figure
    from mindmeld_lfd.sim.render import save_png
    from mindmeld_lfd.sim.scene import get_scene
    from mindmeld_lfd.sim.scripted import drive_scripted, scene_picture
    from mindmeld_lfd.tasks.render import draw_scene

    plt = pyplot()
    scene = get_scene(config.scene)
    run = drive_scripted(scene)
    save_png(scene_picture(scene), out / "scene.png")
    picks = np.linspace(0, len(run.images) - 1, 6).round().astype(int)
    strip = np.concatenate([np.kron(run.images[i], np.ones((4, 4, 1), dtype=np.uint8)) for i in picks], axis=1)
    save_png(strip, out / "camera.png")
    figure, (top, wheel) = plt.subplots(1, 2, figsize=(10, 4))
    top.plot(run.path[:, 0], run.path[:, 1], "--", color="0.5", label="planned path")
    top.plot(run.poses[:, 0], run.poses[:, 1], color="tab:green", label="driven")
    draw_scene(top, scene)
    top.set(
        xlim=(0, scene.width),
        ylim=(0, scene.height),
        aspect="equal",
        xlabel="x (m)",
        ylabel="y (m)",
        title=f"{scene.name}: scripted drive ({run.outcome})",
    )
    top.legend(loc="lower right", fontsize=8)
    wheel.plot(run.times, run.wheel, color="tab:green")
    wheel.set(xlabel="time (s)", ylabel="steering wheel (deg)", ylim=(-560, 560), title="wheel angle")
    wheel.axhline(0, color="0.8", lw=0.8)
    figure.tight_layout()
    save_figure(figure, out / "trajectory.png")
    return {
        "scene": scene.name,
        "outcome": run.outcome,
        "duration_s": run.duration,
        "final_distance_to_goal_m": float(run.distance_to_goal[-1]),
    }


def _rename(frame: pd.DataFrame, prefix: str) -> pd.DataFrame:
    frame = frame.copy()
    frame["participant"] = prefix + frame["participant"].astype(str)
    return frame


def run_demo(config: DemoConfig, out_dir="runs/demo", cache_dir=None) -> dict:
    """Run the whole pipeline into ``out_dir``; returns the summary written to ``summary.json``."""
    from mindmeld_lfd.analysis.participant_kinds import simulated_footer
    from mindmeld_lfd.meld.model import MindMeldConfig
    from mindmeld_lfd.meld.report import evaluate_population, train_model, write_meld_report
    from mindmeld_lfd.provenance import software_versions
    from mindmeld_lfd.style.participants import measure_dataset
    from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
    from mindmeld_lfd.tasks.dataset import from_frame, write_dataset
    from mindmeld_lfd.tasks.io import write_task_set
    from mindmeld_lfd.tasks.render import render_contact_sheet
    from mindmeld_lfd.teachers.figures import plot_teachers
    from mindmeld_lfd.teachers.population import simulate_population_calibration

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # the demo's options and the software they ran with (mindmeld_lfd.provenance)
    (out / "config.json").write_text(json.dumps({**asdict(config), "software": software_versions()}, indent=2) + "\n")
    timings: dict[str, float] = {}
    started = time.perf_counter()

    _say(f"[1/6] sim: scripted drive through {config.scene}")
    drive = _scripted_drive(config, out)
    timings["sim"] = time.perf_counter() - started

    _say("[2/6] tasks: 16 calibration rollouts, optimal labels from the label oracle (cached after the first run)")
    t = time.perf_counter()
    task_set = build_task_set(CalibrationConfig(seed=config.seed), cache_dir=cache_dir)
    write_task_set(task_set, out / "tasks")
    render_contact_sheet(task_set, out / "tasks.png")
    practice = {task.name for task in task_set.practice_tasks}
    timings["tasks"] = time.perf_counter() - t

    _say(
        f"[3/6] teachers: {config.calibration_participants} calibration + {config.test_participants} "
        f"test synthetic teachers label the tasks"
    )
    t = time.perf_counter()
    cal_frame, cal_styles = simulate_population_calibration(config.calibration_participants, config.seed, task_set)
    test_frame, test_styles = simulate_population_calibration(config.test_participants, config.seed + 10_000, task_set)
    cal_frame, cal_styles = _rename(cal_frame, "cal_"), _rename(cal_styles, "cal_")
    test_frame, test_styles = _rename(test_frame, "test_"), _rename(test_styles, "test_")
    calibration = from_frame(cal_frame, "calibration teachers")
    test = from_frame(test_frame, "test teachers")
    write_dataset(calibration, out / "calibration.parquet")
    write_dataset(test, out / "test.parquet")
    styles = pd.concat([cal_styles, test_styles], ignore_index=True)
    styles.to_parquet(out / "styles.parquet", index=False)
    plot_teachers(cal_frame, cal_styles, out / "teachers.png")
    timings["teachers"] = time.perf_counter() - t

    _say("[4/6] style: DTW over/under-correction and delay of every teacher")
    t = time.perf_counter()
    measured = measure_dataset(from_frame(pd.concat([cal_frame, test_frame], ignore_index=True), "all teachers"))
    measured.to_parquet(out / "style_measures.parquet", index=False)
    merged = measured[["participant", "over_under", "delay"]].merge(
        styles[["participant", "log_gain", "tau"]], on="participant"
    )
    from scipy.stats import spearmanr

    style_rho = {
        "over_under_vs_log_gain": float(spearmanr(merged["over_under"], merged["log_gain"])[0]),
        "delay_vs_tau": float(spearmanr(merged["delay"], merged["tau"])[0]),
    }
    timings["style"] = time.perf_counter() - t

    _say("[5/6] meld: meta-train MIND MELD, embed the test teachers, correct and score their labels")
    t = time.perf_counter()
    training_tasks = [name for name in calibration.tasks() if name not in practice]
    train = calibration.subset(tasks=training_tasks)
    changes = {"seed": config.seed, "label_scale": (540.0,), "action_low": (-540.0,), "action_high": (540.0,)}
    if config.max_epochs is not None:
        changes.update(
            max_epochs=config.max_epochs,
            min_epochs=min(MindMeldConfig().min_epochs, config.max_epochs),
            min_window_passes=0,
        )
    model = train_model(train, **changes)
    timings["meld_train"] = time.perf_counter() - t
    model.save(out / "model")
    t = time.perf_counter()
    meld = evaluate_population(model, train, test.subset(tasks=training_tasks), styles=styles)
    footer = simulated_footer(len(train.participants) + len(test.participants))
    written = write_meld_report(meld, out, styles=styles, footer=footer)
    timings["meld_evaluate"] = time.perf_counter() - t

    study = None
    if config.study is not None:
        from mindmeld_lfd.study.demo_study import run_demo_study

        spec = config.study
        _say(
            f"[6/6] study: a small simulated MIND MELD study, {spec.calibration_participants} + "
            f"{spec.test_participants} participants, {spec.iterations} iterations per condition"
        )
        t = time.perf_counter()
        study = run_demo_study(spec, out, config.seed, out / "tasks", cache_dir=cache_dir)
        timings["study"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - started

    summary = {
        "config": asdict(config),
        "scripted_drive": drive,
        "tasks": {
            "calibration": len(task_set.tasks),
            "practice": sorted(practice),
            "outcomes": pd.Series([task.outcome for task in task_set.tasks]).value_counts().to_dict(),
        },
        "style_spearman": style_rho,
        "meld": {
            "in_sample_improvement_mae": meld.in_sample.improvement_mae,
            "in_sample_improvement_mse": meld.in_sample.improvement_mse,
            "held_out_improvement_mae": meld.held_out.improvement_mae,
            "held_out_improvement_mse": meld.held_out.improvement_mse,
            "epochs": model.history_.epochs,
            "best_epoch": model.history_.best_epoch,
            "embedding_vs_true_style_training": meld.style_in_sample.to_dict(orient="records"),
            "embedding_vs_true_style_held_out": meld.style_held_out.to_dict(orient="records"),
            "embedding_vs_dtw_style_training": meld.dtw_in_sample.to_dict(orient="records"),
        },
        "study": study,
        "timings_s": {k: round(v, 2) for k, v in timings.items()},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    (out / "report.md").write_text(_report(summary, meld, written["figure"].name, written["by_style"].name))
    return summary


def _report(summary: dict, meld, figure_name: str, by_style_name: str) -> str:
    from mindmeld_lfd.meld.report import report_markdown
    from mindmeld_lfd.study.demo_study import report_section

    config, timings = summary["config"], summary["timings_s"]
    per_person = meld.held_out.participants.sort_values("participant")
    table = [
        "| participant | MAE before (deg) | MAE after (deg) | MAE improvement | MSE improvement |",
        "|---|---|---|---|---|",
    ]
    table += [
        f"| {r.participant} | {r.mae_before:.1f} | {r.mae_after:.1f} | {r.improvement_mae:.1%} | "
        f"{r.improvement_mse:.1%} |"
        for r in per_person.itertuples()
    ]
    drive = summary["scripted_drive"]
    lines = [
        "# mindmeld-lfd demo report",
        "",
        f"Command: `mindmeld-lfd demo{' --quick' if config['quick'] else ''} --seed {config['seed']}`. "
        "Everything below is **simulated**: the teachers are synthetic, with styles drawn from the "
        "documented population distributions (`mindmeld_lfd.teachers.style_model`); no real person is involved.",
        "",
        "## Simulator",
        f"A scripted car drove `{drive['scene']}`: {drive['outcome']} after {drive['duration_s']:.1f} s.",
        "",
        "![scene](scene.png)",
        "",
        "![trajectory](trajectory.png)",
        "",
        "Front camera (64 x 32), six moments:",
        "",
        "![camera](camera.png)",
        "",
        "## Calibration tasks",
        f"{summary['tasks']['calibration']} Wizard-of-Oz rollouts; practice tasks "
        f"{', '.join(summary['tasks']['practice'])} are left out of training; outcomes {summary['tasks']['outcomes']}.",
        "",
        "![tasks](tasks.png)",
        "",
        "## Synthetic teachers and their DTW style",
        f"{config['calibration_participants']} calibration and {config['test_participants']} test teachers. "
        f"Spearman(DTW over/under, true log gain) = {summary['style_spearman']['over_under_vs_log_gain']:.3f}; "
        f"Spearman(DTW delay, true tau) = {summary['style_spearman']['delay_vs_tau']:.3f}.",
        "",
        "![teachers](teachers.png)",
        "",
        report_markdown(meld, figure_name, by_style_name),
        "Per held-out test teacher (embedded from the first half of their tasks, scored on the other half):",
        "",
        *table,
        "",
        *(report_section(summary["study"]) if summary.get("study") else []),
        "## Time",
        ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()),
        "",
    ]
    return "\n".join(lines)
