"""The ``demo`` command: the whole pipeline on simulated teachers, into a report."""

from __future__ import annotations

from mindmeld_lfd.cli.parser import folder_argument, seed_argument


def add_commands(sub) -> None:
    p = sub.add_parser("demo", help="run the whole pipeline on simulated teachers and write a report")
    p.add_argument("--out", type=folder_argument, default="runs/demo", help="output folder (default runs/demo)")
    p.add_argument("--seed", type=seed_argument, default=0, help="seed of every random draw (default 0)")
    p.add_argument(
        "--quick", action="store_true", help="a first look: 16 + 8 teachers, 25 epochs (about 3.5 min on 2 cores)"
    )
    p.add_argument(
        "--cache-dir",
        type=folder_argument,
        default=None,
        help="label-oracle cache (default: $MINDMELD_LFD_CACHE/oracle, else ~/.cache/mindmeld-lfd/oracle)",
    )
    p.set_defaults(handler=_run_demo)


def _run_demo(args) -> int:
    from mindmeld_lfd.artifacts import DEMO
    from mindmeld_lfd.cli.outputs import check_output_folder
    from mindmeld_lfd.demo import DemoConfig, run_demo

    check_output_folder(args.out, DEMO, resume=True)  # an earlier demo run is rewritten (make demo); nothing else
    config = DemoConfig.quick_config(args.seed) if args.quick else DemoConfig(seed=args.seed)
    summary = run_demo(config, args.out, cache_dir=args.cache_dir)
    meld = summary["meld"]
    print(
        f"\nscripted drive: {summary['scripted_drive']['outcome']} in {summary['scripted_drive']['duration_s']:.1f} s"
        f"\nstyle: Spearman over/under vs log gain {summary['style_spearman']['over_under_vs_log_gain']:.3f}, "
        f"delay vs tau {summary['style_spearman']['delay_vs_tau']:.3f}"
        f"\nMIND MELD label improvement (MAE): in-sample {meld['in_sample_improvement_mae']:.1%}, "
        f"held-out {meld['held_out_improvement_mae']:.1%}"
        f"\nwrote {args.out}/report.md in {summary['timings_s']['total']:.0f} s"
    )
    return 0
