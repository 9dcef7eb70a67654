"""The ``expert`` command: check the ground-truth label oracle in closed loop, also executed imperfectly."""

from __future__ import annotations

from mindmeld_lfd.cli.parser import Parser, folder_argument, seed_argument


def add_commands(sub) -> None:
    p = sub.add_parser("expert", help="the ground-truth label oracle: check it in closed loop")
    expert = p.add_subparsers(dest="expert_command", metavar="EXPERT_COMMAND", parser_class=Parser, required=True)
    check = expert.add_parser("check", help="drive every named scene and N generated scenes with the oracle")
    check.add_argument(
        "--scenes",
        type=int,
        default=20,
        help="how many generated scenes (difficulty 0.5) besides the named ones (default: 20)",
    )
    check.add_argument("--seed", type=seed_argument, default=0, help="seed of the first generated scene (default: 0)")
    check.add_argument(
        "--gain", type=float, default=1.0, help="execute the oracle's command times this (default: 1, exactly)"
    )
    check.add_argument("--delay", type=float, default=0.0, help="execute the command this many seconds late")
    check.add_argument("--noise", type=float, default=0.0, help="add white noise of this sd (wheel degrees)")
    check.add_argument("--json", action="store_true", help="print the full result as JSON")
    check.add_argument(
        "--cache-dir",
        type=folder_argument,
        default=None,
        help="label-oracle cache (default: $MINDMELD_LFD_CACHE/oracle or ~/.cache/mindmeld-lfd/oracle)",
    )
    check.set_defaults(handler=_expert_check)


def _expert_check(args) -> int:
    import json

    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.expert.closed_loop import check_oracle
    from mindmeld_lfd.sim.procedural import generate_scene
    from mindmeld_lfd.sim.scene import NAMED_SCENES

    if args.scenes < 0:
        raise ConfigError(f"--scenes must be >= 0, got {args.scenes}")
    if not (0.0 < args.gain <= 2.0):
        raise ConfigError(f"--gain must be in (0, 2], got {args.gain}")
    if not (0.0 <= args.delay <= 2.0):
        raise ConfigError(f"--delay must be in [0, 2] seconds, got {args.delay}")
    if not (0.0 <= args.noise <= 540.0):
        raise ConfigError(f"--noise must be in [0, 540] wheel degrees, got {args.noise}")
    execution = {"gain": args.gain, "delay": args.delay, "noise": args.noise, "seed": args.seed}
    scenes = list(NAMED_SCENES.values()) + [generate_scene(args.seed + i, 0.5) for i in range(args.scenes)]
    result = check_oracle(scenes, cache_dir=args.cache_dir, progress=True, **execution)
    result = {"seed": args.seed, "generated_scenes": args.scenes, "execution": execution, **result}
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for r in result["scenes"]:
            print(
                f"{r['scene']:<24} {r['outcome']:<9} {r['time']:6.1f} s  clearance {r['min_clearance']:5.2f} m"
                + (f"  {r['error']}" if r["error"] else "")
            )
        print(
            f"success rate {result['success_rate']:.1%}, collision rate {result['collision_rate']:.1%} "
            f"over {len(result['scenes'])} scenes"
        )
    return 0
