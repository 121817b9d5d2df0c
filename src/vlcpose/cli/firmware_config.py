"""`vlcpose firmware-config`: the transmitter sketch's lines for one luminaire of a site file."""

from __future__ import annotations


def add_parser(commands) -> None:
    """The `firmware-config` command's arguments."""
    p = commands.add_parser("firmware-config", help="the transmitter sketch's lines for one luminaire of a site file")
    p.add_argument(
        "--site",
        required=True,
        help='site file, YAML or JSON: {"luminaires": [{"id": N, "vertices": [[x, y, z] x 4]}]},'
        " metres, P1..P4 (vlcpose.Site)",
    )
    p.add_argument("--id", type=int, required=True, help="the luminaire's id in the site file")
    p.set_defaults(run=run)


def run(args) -> int:
    """The lines to paste into the transmitter sketch for one luminaire of a site file."""
    from ..vlc.firmware import site_luminaire, sketch_config

    print(sketch_config(site_luminaire(args.site, args.id), args.id))
    return 0
