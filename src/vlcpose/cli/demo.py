"""`vlcpose demo`: the bundled default capture, the paper's experiment, rendered, located and
compared with the truth."""

from __future__ import annotations


def add_parser(commands) -> None:
    """The `demo` command's arguments."""
    p = commands.add_parser("demo", help="render the paper's experiment, locate the camera, compare with the truth")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--out", default="results/demo_scene.png", help="picture of the scene (default results/demo_scene.png)"
    )
    p.set_defaults(run=run)


def run(args) -> int:
    """The bundled default capture, the paper's experiment: rendered, located, compared with the truth."""
    from ..paper.demo import run_demo

    return run_demo(seed=args.seed, out=args.out)
