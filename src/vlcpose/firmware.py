"""The transmitter's configuration: a site's luminaire as the lines of the Arduino sketch that set it.

A site file is JSON, vertices in metres in broadcast order P1..P4 (docs/conventions.md):

    {"luminaires": [{"id": 1, "vertices": [[0, 0, 1.75], [0, 0.4, 1.75], [0.4, 0.4, 1.75], [0.4, 0, 1.75]]}]}

`sketch_config` prints the vertices as the frame carries them (P1 and the two edges rounded to the
millimetre, P3 = P1 + E2 + E4), so the sketch broadcasts exactly what `vlc.encode` would, and
its compile-time check (firmware/vlc_frame.h) agrees.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import VlcposeError
from .luminaire import Luminaire
from .vlc.frame import encode, quantise


class SiteError(VlcposeError):
    """A site file that is missing or malformed, or that lacks the luminaire asked for."""


def load_site(site) -> dict[int, Luminaire]:
    """The luminaires of a site file by id."""
    path = Path(site)
    if not path.is_file():
        raise SiteError(f"site {str(path)!r} does not exist")
    try:
        values = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SiteError(f"site {str(path)!r} is not valid JSON: {exc}") from exc
    entries = values.get("luminaires") if isinstance(values, dict) else None
    if not isinstance(entries, list) or not entries:
        raise SiteError(f"site {str(path)!r} must hold an object with a non-empty list \"luminaires\"")
    luminaires = {}
    for k, entry in enumerate(entries):
        where = f"site {str(path)!r}, luminaires[{k}]"
        if not isinstance(entry, dict) or set(entry) != {"id", "vertices"}:
            raise SiteError(f"{where}: expected an object with exactly \"id\" and \"vertices\"")
        luminaire_id = entry["id"]
        if isinstance(luminaire_id, bool) or not isinstance(luminaire_id, int) or not 0 <= luminaire_id < 1 << 16:
            raise SiteError(f"{where}: id must be an integer in [0, 65535], got {luminaire_id!r}")
        if luminaire_id in luminaires:
            raise SiteError(f"{where}: id {luminaire_id} is already taken by an earlier luminaire")
        try:
            vertices = np.array(entry["vertices"], dtype=float)
        except (TypeError, ValueError) as exc:
            raise SiteError(f"{where}: vertices must be 4 x 3 numbers (metres): {exc}") from exc
        try:
            luminaires[luminaire_id] = Luminaire(vertices)
        except VlcposeError as exc:
            raise SiteError(f"{where}: {exc}") from exc
    return luminaires


def site_luminaire(site, luminaire_id: int) -> Luminaire:
    """The luminaire of a site file that has id `luminaire_id`."""
    luminaires = load_site(site)
    if luminaire_id not in luminaires:
        raise SiteError(f"luminaire_id {luminaire_id!r}: site {str(site)!r} has only ids"
                        f" {', '.join(map(str, sorted(luminaires)))}")
    return luminaires[luminaire_id]


def sketch_config(luminaire: Luminaire, luminaire_id: int) -> str:
    """The two lines of firmware/arduino/vlcpose_tx/vlcpose_tx.ino that set the broadcast
    luminaire and id. Raises `vlc.VlcError` where `vlc.encode` would."""
    encode(luminaire, luminaire_id)  # raises with encode's own messages
    p1, e2, e4 = quantise(luminaire)
    vertices = ", ".join("{" + ", ".join(map(str, v.tolist())) + "}" for v in (p1, p1 + e2, p1 + e2 + e4, p1 + e4))
    return (f"static constexpr int32_t VERTICES_MM[4][3] = {{{vertices}}};\n"
            f"static constexpr int32_t LUMINAIRE_ID = {luminaire_id};")
