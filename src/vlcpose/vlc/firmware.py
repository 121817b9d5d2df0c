"""The transmitter's configuration: a site's luminaire as the lines of the Arduino sketch that set it.

A site file is YAML or JSON (`vlcpose.Site`), vertices in metres in broadcast order P1..P4
(docs/conventions.md):

    luminaires:
      - id: 1
        vertices: [[0, 0, 1.75], [0, 0.4, 1.75], [0.4, 0.4, 1.75], [0.4, 0, 1.75]]

`sketch_config` prints the vertices as the frame carries them (P1 and the two edges rounded to the
millimetre, P3 = P1 + E2 + E4), so the sketch broadcasts exactly what `vlc.encode` would, and
its compile-time check (firmware/vlc_frame.h) agrees.
"""

from __future__ import annotations

from ..errors import SiteError
from ..model.luminaire import Luminaire
from ..model.site import Site
from .frame import encode, quantise


def site_luminaire(site, luminaire_id: int) -> Luminaire:
    """The luminaire of a site file (`Site.load`) that has id `luminaire_id`."""
    luminaires = Site.load(site).luminaires
    if luminaire_id not in luminaires:
        ids = ", ".join(map(str, sorted(luminaires)))
        raise SiteError(
            f"luminaire_id {luminaire_id!r}: site {str(site)!r} has " + (f"only ids {ids}" if ids else "no luminaires")
        )
    return luminaires[luminaire_id]


def sketch_config(luminaire: Luminaire, luminaire_id: int) -> str:
    """The two lines of firmware/arduino/vlcpose_tx/vlcpose_tx.ino that set the broadcast
    luminaire and id. Raises `vlc.VlcError` where `vlc.encode` would."""
    encode(luminaire, luminaire_id)  # raises with encode's own messages
    p1, e2, e4 = quantise(luminaire)
    vertices = ", ".join("{" + ", ".join(map(str, v.tolist())) + "}" for v in (p1, p1 + e2, p1 + e2 + e4, p1 + e4))
    return (
        f"static constexpr int32_t VERTICES_MM[4][3] = {{{vertices}}};\n"
        f"static constexpr int32_t LUMINAIRE_ID = {luminaire_id};"
    )
