"""Writes the shared VLC test vectors (run only when the frame format's version changes):
.venv/bin/python tests/vectors/generate.py. Each vector is checked by tests/vlc/test_vlc.py (Python)
and firmware/test_vectors.c (C)."""

import json
from pathlib import Path

import numpy as np

import vlcpose
from vlcpose.vlc import encode
from vlcpose.vlc.frame import quantise

CASES = {
    "paper_experiment": (np.array([[0, 0, 1750], [0, 400, 1750], [400, 400, 1750], [400, 0, 1750]]), 1),
    "table2_level": (np.array([[1900, 2300, 3000], [1900, 2700, 3000], [3100, 2700, 3000], [3100, 2300, 3000]]), 0),
    "tilted_20deg": (None, 513),
    "negative_far": (
        np.array(
            [
                [-2097152, 2097151, -5],
                [-2097152, 2097151 - 8192, 8186],
                [-2097152 + 8191, 2097151 - 8192, 8186 + 3],
                [-2097152 + 8191, 2097151, -2],
            ]
        ),
        65535,
    ),
}


def main():
    here = Path(__file__).parent
    for name, (vertices_mm, luminaire_id) in CASES.items():
        if vertices_mm is None:
            luminaire = vlcpose.Luminaire.rectangle(1.2, 0.6, (2.5, 2.5, 3.0), 20.0)
            p1, e2, e4 = quantise(luminaire)
            vertices_mm = np.stack((p1, p1 + e2, p1 + e2 + e4, p1 + e4))
        luminaire = vlcpose.Luminaire(vertices_mm / 1000.0, tolerance=0.05)
        chips = "".join(map(str, encode(luminaire, luminaire_id)))
        record = {"name": name, "vertices_mm": vertices_mm.tolist(), "luminaire_id": luminaire_id, "chips": chips}
        (here / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
