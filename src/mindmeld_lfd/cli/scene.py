"""The ``scene`` commands: list the named driving scenes, render one (top-down beside the camera)."""

from __future__ import annotations

from mindmeld_lfd.cli.outputs import add_overwrite_option, check_output_file
from mindmeld_lfd.cli.parser import Parser, seed_argument


def add_commands(sub) -> None:
    p = sub.add_parser("scene", help="the driving scenes: list them, render one (top-down and camera)")
    scene = p.add_subparsers(dest="scene_command", metavar="SCENE_COMMAND", parser_class=Parser, required=True)
    listing = scene.add_parser("list", help="a table of the named scenes")
    listing.set_defaults(handler=_scene_list)
    render = scene.add_parser("render", help="write a PNG: the scene from above beside the front camera view")
    render.add_argument("name", metavar="NAME", help="a named scene (see `scene list`) or 'generated'")
    render.add_argument("--out", required=True, help="PNG file to write")
    render.add_argument("--seed", type=seed_argument, default=None, help="seed of the generated scene (NAME=generated)")
    render.add_argument(
        "--difficulty",
        type=float,
        default=None,
        help="difficulty in [0, 1] of the generated scene (NAME=generated; default 0.5)",
    )
    render.add_argument(
        "--pixels-per-meter",
        type=float,
        default=12.0,
        help="top-down resolution, > 0 (default: 12); the top-down view is at most 5,000 px a side",
    )
    add_overwrite_option(render, "a picture")
    render.set_defaults(handler=_scene_render)


def _scene_list(args) -> int:
    from mindmeld_lfd.sim.scene import NAMED_SCENES

    rows = [("name", "obstacles", "start (x, y, heading)", "goal (x, y, r)", "time limit", "description")]
    for s in NAMED_SCENES.values():
        rows.append(
            (
                s.name,
                f"{len(s.circles)} circles, {len(s.boxes)} boxes",
                f"({s.start.x:g}, {s.start.y:g}, {s.start.heading:.2f})",
                f"({s.goal.x:g}, {s.goal.y:g}, {s.goal.radius:g})",
                f"{s.time_limit:g} s",
                s.description,
            )
        )
    rows.append(
        (
            "generated",
            "2 to 12",
            "seeded",
            "seeded",
            "30 s",
            "procedural: `scene render generated --seed S --difficulty D`",
        )
    )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    return 0


def _scene_render(args) -> int:
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.sim.procedural import generate_scene
    from mindmeld_lfd.sim.scene import get_scene

    if args.name == "generated":
        seed = 0 if args.seed is None else args.seed
        difficulty = 0.5 if args.difficulty is None else args.difficulty
        scene = generate_scene(seed, difficulty)
    else:
        if args.seed is not None or args.difficulty is not None:
            raise ConfigError(f"--seed and --difficulty apply to NAME=generated only, not to {args.name!r}")
        scene = get_scene(args.name)
    if not str(args.out).lower().endswith(".png"):
        raise ConfigError(f"--out {args.out}: the picture is a PNG; give a file name ending in .png")
    check_output_file(args.out, overwrite=args.overwrite)  # before the drive
    from mindmeld_lfd.sim.render import check_pixels_per_meter, save_png

    check_pixels_per_meter(scene, args.pixels_per_meter, name="--pixels-per-meter")  # before the drive
    from mindmeld_lfd.sim.scripted import scene_picture

    path = save_png(scene_picture(scene, pixels_per_meter=args.pixels_per_meter), args.out)
    print(f"wrote {path} ({scene.name})")
    return 0
