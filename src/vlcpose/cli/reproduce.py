"""`vlcpose reproduce`: the paper's figures as PNG, CSV and Markdown."""

from __future__ import annotations

from ..paper.reproduce import ALL
from .arguments import COUNT, NON_NEGATIVE


def add_parser(commands) -> None:
    """The `reproduce` command's arguments."""
    p = commands.add_parser("reproduce", help="regenerate the paper's Figs. 3-8 and 10 (plot, CSV, table)")
    p.add_argument("figures", nargs="+", choices=list(ALL) + ["all"])
    p.add_argument("--runs", type=COUNT, default=1000, help="Monte Carlo runs per point (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument(
        "--height-range",
        type=NON_NEGATIVE,
        nargs=2,
        default=(0.0, 2.0),
        help="receiver heights, metres (default 0 2; the paper does not state them)",
    )
    p.add_argument(
        "--aim-offset",
        type=float,
        default=10.0,
        help="largest angle between the optical axis and the luminaire, degrees (default 10)",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    """The paper's figures as PNG, CSV and Markdown."""
    from ..paper.reproduce import reproduce

    scene_options = {"height_range": tuple(args.height_range), "aim_offset_deg": args.aim_offset}
    for path in reproduce(args.figures, runs=args.runs, seed=args.seed, out=args.out, scene_options=scene_options):
        print(path)
    return 0
