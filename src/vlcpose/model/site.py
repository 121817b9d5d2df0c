"""A site: the luminaires and tone beacons of an installation, world metres, and its YAML/JSON file.

luminaires:            # optional: VLC luminaires, P1..P4 in broadcast order (docs/conventions.md)
  - id: 7
    vertices: [[0, 0, 2.46], [0, 0.7366, 2.46], [0.7112, 0.7366, 2.46], [0.7112, 0, 2.46]]
    kind: leds         # optional: "panel" (the default) or "leds", four point LEDs at the vertices
beacons:               # optional: point LEDs, each modulated with its own tone
  - frequency: 2000    # Hz
    position: [0.3556, 0.3683, 2.46]
    position_sigma: 0.01   # optional: this beacon's own map error, m (overrides the top level's)
position_sigma: 0.003  # optional: the map's error, m, of every beacon and luminaire vertex
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..checks import finite, positive_scalar, prefixed, trailing_shape
from ..errors import SiteError, VlcposeError
from .documents import parse_yaml_or_json, read_text
from .luminaire import Luminaire, checked_id

# Hz. A blob about 50 rows tall, read one row every ~21 us (the Luxapose phone: 1/47,540 s),
# shows its tone for T ~ 1 ms: a Fourier analysis of its bands has bins 1/T ~ 1 kHz apart. The
# one tone a blob carries is measured to a fraction of a bin: the Cramer-Rao bound for one tone in
# N = 50 samples is sqrt(12 / N) / (2 pi T sqrt(SNR)) ~ 74 Hz / sqrt(SNR), about 25 Hz at a
# band-contrast-to-noise power ratio of 10 per row. Tones 100 Hz apart are then four standard
# deviations apart: closer ones such a camera cannot tell apart reliably.
DEFAULT_MIN_FREQUENCY_SEPARATION = 100.0
_ENTRY_KEYS = {"luminaires": ("id", "vertices"), "beacons": ("frequency", "position")}
# Keys an entry may hold beyond _ENTRY_KEYS, with the value an absent one stands for: a site file
# written before luminaires had kinds reads as it did (every luminaire a panel).
_OPTIONAL_KEYS: dict[str, dict[str, str | None]] = {
    "luminaires": {"kind": "panel"},
    "beacons": {"position_sigma": None},
}
# Keys of a site file beside its two lists.
_TOP_KEYS = ("position_sigma",)
# What a luminaire is made of: a bright panel with its transmitting LED at P1, or four point LEDs
# at its vertices, the one at P1 the transmitter.
PANEL, LEDS = "panel", "leds"
KINDS = (PANEL, LEDS)


# Its own constructor: the fields hold what it stores (a read-only mapping, arrays, every kind and
# sigma filled in), the constructor takes what a caller has (pairs, lists, None for the defaults).
@dataclass(frozen=True, eq=False, init=False)
class Site:
    """What is known of an installation: its VLC luminaires and its tone beacons.

    luminaires: the luminaires by id, a read-only mapping in the order given. Given as a mapping
        {id: Luminaire} or as a sequence of (id, Luminaire) pairs; vertices (4, 3) in metres stand
        for a Luminaire. An id is an integer in [0, 65535] (the VLC frame's 16-bit field).
    beacon_frequencies: (B,) float, Hz, each beacon's tone, finite and positive.
    beacon_positions: (B, 3) float, metres, world frame, each beacon's position.
    kinds: {id: "panel" or "leds"}, read-only, one a luminaire in the luminaires' order: a bright
        panel (`PANEL`, the default for an id not given) or four point LEDs at its vertices (`LEDS`).
    position_sigma: m, how well the map is known: the standard deviation of each coordinate of
        every beacon's position and luminaire vertex (0, the default: a map taken as exact).
    beacon_position_sigmas: (B,) m, each beacon's own, read-only; given as None (every beacon
        `position_sigma`) or one value a beacon, None where the beacon takes `position_sigma`.
        A pose weighs each point by its pixel noise with its position's error projected through
        the pose (`solve_points(..., world_sigma_m=)`), so a tape-measured map gives honest
        error bars rather than "inconsistent".
    min_frequency_separation: Hz, how far apart two beacons' tones must be
        (`DEFAULT_MIN_FREQUENCY_SEPARATION`, 100 Hz: the least spacing a camera that sees each
        tone for about 1 ms tells apart reliably; see its comment). A camera that sees its tones
        longer may pass less, a site meant for phones is better built with more (Luxapose: 500 Hz).

    A site holds at least one luminaire or beacon. Errors are `SiteError`s naming the entry as a
    site file does: `luminaires[k]` (the k-th pair, or the key k of a mapping) and `beacons[k]`
    (beacon_frequencies[k] at beacon_positions[k]).

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> site = vlcpose.Site(luminaires={7: luminaire}, beacon_frequencies=[2000.0], beacon_positions=[[0.0, 0.0, 2.46]])
    >>> sorted(site.luminaires), site.beacon_positions.shape
    ([7], (1, 3))
    """

    luminaires: Mapping[int, Luminaire]
    beacon_frequencies: np.ndarray
    beacon_positions: np.ndarray
    min_frequency_separation: float
    kinds: Mapping[int, str]
    position_sigma: float
    beacon_position_sigmas: np.ndarray

    def __init__(
        self,
        luminaires: Mapping[int, Luminaire | ArrayLike] | Iterable[tuple[int, Luminaire | ArrayLike]] = (),
        beacon_frequencies: ArrayLike = (),
        beacon_positions: ArrayLike = (),
        *,
        min_frequency_separation: float = DEFAULT_MIN_FREQUENCY_SEPARATION,
        kinds: Mapping[int, str] | None = None,
        position_sigma: float = 0.0,
        beacon_position_sigmas: Iterable[float | None] | None = None,
    ) -> None:
        try:
            separation = positive_scalar(min_frequency_separation, "min_frequency_separation")
        except VlcposeError as exc:
            raise SiteError(str(exc)) from exc
        checked_sigma = _sigma(position_sigma, "position_sigma")
        checked = _luminaires(luminaires)
        checked_kinds = _kinds(kinds, checked)
        frequencies, positions = _beacons(beacon_frequencies, beacon_positions)
        if not checked and frequencies.size == 0:
            raise SiteError("a site needs at least one luminaire or beacon; it has neither")
        _check_separation(frequencies, separation)
        sigmas = _beacon_sigmas(beacon_position_sigmas, frequencies.size, checked_sigma)
        for name, value in (
            ("luminaires", checked),
            ("beacon_frequencies", frequencies),
            ("beacon_positions", positions),
            ("min_frequency_separation", separation),
            ("kinds", checked_kinds),
            ("position_sigma", checked_sigma),
            ("beacon_position_sigmas", sigmas),
        ):
            object.__setattr__(self, name, value)

    @classmethod
    def load(cls, path, *, min_frequency_separation: float = DEFAULT_MIN_FREQUENCY_SEPARATION) -> Site:
        """The site of a YAML or JSON file (JSON for a `.json` file, else YAML; module docstring)."""
        path = Path(path)
        values = parse_yaml_or_json(read_text(path, SiteError, "site"), path, SiteError, "site")
        return cls.from_dict(values, str(path), min_frequency_separation=min_frequency_separation)

    @classmethod
    def from_dict(
        cls, values, source: str | None = None, *, min_frequency_separation: float = DEFAULT_MIN_FREQUENCY_SEPARATION
    ) -> Site:
        """The site of a mapping as a site file holds it: {"luminaires": [{"id", "vertices"}, ...],
        "beacons": [{"frequency", "position"}, ...]}, either list optional (or null). source:
        where the values come from (a file's path), named in errors."""
        with prefixed(SiteError, "site" if source is None else f"site {source!r}"):
            if not isinstance(values, Mapping):
                raise SiteError(f'must hold a mapping with "luminaires" and/or "beacons", got {type(values).__name__}')
            unknown = sorted(map(str, set(values) - set(_ENTRY_KEYS) - set(_TOP_KEYS)))
            if unknown:
                raise SiteError(
                    f"unknown key(s) {', '.join(unknown)}: a site holds luminaires, beacons and"
                    " (optional) position_sigma"
                )
            luminaires = _entries(values, "luminaires")
            beacons = _entries(values, "beacons")
            # Each kind and sigma checked by its entry first, so that an error names the entry as the
            # file has it.
            kinds = [_kind(kind, f"luminaires[{k}]") for k, (_, _, kind) in enumerate(luminaires)]
            sigmas = [
                None if sigma is None else _sigma(sigma, f"beacons[{k}]: position_sigma")
                for k, (_, _, sigma) in enumerate(beacons)
            ]
            site = cls(
                [(i, v) for i, v, _ in luminaires],
                [f for f, _, _ in beacons],
                [p for _, p, _ in beacons],
                min_frequency_separation=min_frequency_separation,
                position_sigma=values.get("position_sigma", 0.0),
                beacon_position_sigmas=sigmas,
            )
            # The site keeps the entries' order (a repeated id is refused), so the kinds line up.
            object.__setattr__(site, "kinds", MappingProxyType(dict(zip(site.luminaires, kinds))))
            return site

    def to_dict(self) -> dict:
        """The mapping a site file holds, plain lists and numbers (json.dump and yaml.safe_dump
        write it as `load` reads it)."""
        # A panel's entry is written without its kind, an exact map without its sigmas: the file
        # reads as before kinds and sigmas existed.
        values: dict[str, Any] = {
            "luminaires": [
                {
                    "id": k,
                    "vertices": v.vertices_world.tolist(),
                    **({} if self.kinds[k] == PANEL else {"kind": self.kinds[k]}),
                }
                for k, v in self.luminaires.items()
            ],
            "beacons": [
                {
                    "frequency": float(f),
                    "position": p.tolist(),
                    **({} if s == self.position_sigma else {"position_sigma": float(s)}),
                }
                for f, p, s in zip(self.beacon_frequencies, self.beacon_positions, self.beacon_position_sigmas)
            ],
        }
        if self.position_sigma:
            values["position_sigma"] = self.position_sigma
        return values

    def with_position_sigma(self, sigma: float) -> Site:
        """This site with every beacon's and luminaire vertex's map error `sigma` (m)."""
        return Site(
            self.luminaires,
            self.beacon_frequencies,
            self.beacon_positions,
            min_frequency_separation=self.min_frequency_separation,
            kinds=self.kinds,
            position_sigma=sigma,
        )

    def __eq__(self, other) -> bool:
        """Equal ids with equal luminaires (vertices, tolerance and kind), equal beacons in the same
        order, and the same separation."""
        if not isinstance(other, Site):
            return NotImplemented
        same_luminaires = self.luminaires.keys() == other.luminaires.keys() and all(
            np.array_equal(v.vertices_world, other.luminaires[k].vertices_world)
            and v.tolerance == other.luminaires[k].tolerance
            and self.kinds[k] == other.kinds[k]
            for k, v in self.luminaires.items()
        )
        return (
            same_luminaires
            and np.array_equal(self.beacon_frequencies, other.beacon_frequencies)
            and np.array_equal(self.beacon_positions, other.beacon_positions)
            and np.array_equal(self.beacon_position_sigmas, other.beacon_position_sigmas)
            and self.position_sigma == other.position_sigma
            and self.min_frequency_separation == other.min_frequency_separation
        )


def _entries(values: Mapping, section: str) -> list[tuple]:
    """The entries of `section` ("luminaires" or "beacons") of a site file, each the tuple of its
    values in the order of `_ENTRY_KEYS` then `_OPTIONAL_KEYS` (an absent optional one its default);
    an absent or null section has none."""
    entries = values.get(section)
    if entries is None:
        return []
    if not isinstance(entries, list):
        raise SiteError(f"{section} must be a list of entries, got {type(entries).__name__}")
    keys = _ENTRY_KEYS[section]
    optional = _OPTIONAL_KEYS[section]
    allowed = " and ".join(keys) + "".join(f" (optional: {key})" for key in optional)
    rows = []
    for k, entry in enumerate(entries):
        where = f"{section}[{k}]"
        if not isinstance(entry, Mapping):
            raise SiteError(f"{where} must be a mapping with {' and '.join(keys)}, got {type(entry).__name__}")
        missing = [key for key in keys if key not in entry]
        if missing:
            raise SiteError(f"{where} lacks {', '.join(missing)} (an entry holds {' and '.join(keys)})")
        unknown = sorted(map(str, set(entry) - set(keys) - set(optional)))
        if unknown:
            raise SiteError(f"{where}: unknown key(s) {', '.join(unknown)} (an entry holds {allowed})")
        rows.append(tuple(entry[key] for key in keys) + tuple(entry.get(key, value) for key, value in optional.items()))
    return rows


def _luminaires(values) -> Mapping[int, Luminaire]:
    """A read-only {id: Luminaire} from a mapping or from (id, luminaire) pairs."""
    if isinstance(values, Mapping):
        named = [(f"luminaires[{key!r}]", (key, value)) for key, value in values.items()]
    else:
        try:
            named = [(f"luminaires[{k}]", pair) for k, pair in enumerate(values)]
        except TypeError:
            raise SiteError(
                f"luminaires must be a mapping {{id: Luminaire}} or (id, Luminaire) pairs, got {type(values).__name__}"
            ) from None
    luminaires = {}
    for where, pair in named:
        if not (isinstance(pair, tuple | list) and len(pair) == 2):
            raise SiteError(f"{where} must be an (id, Luminaire) pair, got {pair!r}")
        with prefixed(SiteError, where):
            luminaire_id = checked_id(pair[0])
            luminaire = pair[1] if isinstance(pair[1], Luminaire) else Luminaire(pair[1])
        if luminaire_id in luminaires:
            raise SiteError(f"{where}: id {luminaire_id} is already taken by an earlier luminaire")
        luminaires[luminaire_id] = luminaire
    return MappingProxyType(luminaires)


def _kind(kind, where: str) -> str:
    """`kind` checked to be one of KINDS; SiteError naming `where` (a luminaire's entry) if not."""
    if not (isinstance(kind, str) and kind in KINDS):
        raise SiteError(f"{where}: kind must be {' or '.join(map(repr, KINDS))}, got {kind!r}")
    return kind


def _kinds(kinds, luminaires: Mapping[int, Luminaire]) -> Mapping[int, str]:
    """A read-only {id: kind} for every luminaire, PANEL for those `kinds` does not name."""
    if kinds is None:
        kinds = {}
    if not isinstance(kinds, Mapping):
        raise SiteError(f"kinds must be a mapping {{id: {' or '.join(map(repr, KINDS))}}}, got {type(kinds).__name__}")
    strangers = [key for key in kinds if key not in luminaires]
    if strangers:
        raise SiteError(f"kinds[{strangers[0]!r}]: no luminaire of the site has that id")
    return MappingProxyType({i: _kind(kinds.get(i, PANEL), f"kinds[{i!r}]") for i in luminaires})


def _beacons(frequencies, positions) -> tuple[np.ndarray, np.ndarray]:
    """(B,) frequencies and (B, 3) positions, each beacon checked by name; read-only arrays."""
    try:
        frequencies, positions = list(frequencies), list(positions)
    except TypeError:
        raise SiteError("beacon_frequencies and beacon_positions must be sequences, one value a beacon") from None
    if len(frequencies) != len(positions):
        raise SiteError(
            f"beacon_frequencies holds {len(frequencies)} values and beacon_positions"
            f" {len(positions)}: they must hold one a beacon"
        )
    checked_frequencies, checked_positions = np.empty(len(frequencies)), np.empty((len(positions), 3))
    for k, (frequency, position) in enumerate(zip(frequencies, positions)):
        with prefixed(SiteError, f"beacons[{k}]"):
            checked_frequencies[k] = positive_scalar(frequency, "frequency")
            checked_positions[k] = finite(trailing_shape(position, "position", (3,), batch=False), "position")
    checked_frequencies.setflags(write=False)
    checked_positions.setflags(write=False)
    return checked_frequencies, checked_positions


def _sigma(value, name: str) -> float:
    """A map error in metres: a finite number >= 0, else a SiteError naming it."""
    number = float("nan")
    if not isinstance(value, bool):
        try:
            number = float(value)
        except (TypeError, ValueError):
            pass
    if not (np.isfinite(number) and number >= 0):
        raise SiteError(f"{name} must be a finite number of metres >= 0, got {value!r}")
    return number


def _beacon_sigmas(values, count: int, default: float) -> np.ndarray:
    """(B,) read-only map errors of the beacons: each one's own where given, else `default`."""
    if values is None:
        values = [None] * count
    try:
        values = list(values)
    except TypeError:
        raise SiteError("beacon_position_sigmas must be None or one value (or None) a beacon") from None
    if len(values) != count:
        raise SiteError(f"beacon_position_sigmas holds {len(values)} values for {count} beacons: one a beacon")
    sigmas = np.array(
        [default if v is None else _sigma(v, f"beacons[{k}]: position_sigma") for k, v in enumerate(values)],
        dtype=float,
    ).reshape(count)
    sigmas.setflags(write=False)
    return sigmas


def _check_separation(frequencies: np.ndarray, separation: float) -> None:
    """SiteError naming the closest two beacons when their tones are nearer than `separation`."""
    if frequencies.size < 2:
        return
    order = np.argsort(frequencies, kind="stable")
    gaps = np.diff(frequencies[order])
    closest = int(np.argmin(gaps))
    if gaps[closest] >= separation:
        return
    i, j = sorted(order[closest : closest + 2].tolist())
    if gaps[closest] == 0:
        raise SiteError(f"beacons[{i}] and beacons[{j}] have the same frequency, {frequencies[i]:g} Hz")
    raise SiteError(
        f"beacons[{i}] ({frequencies[i]:g} Hz) and beacons[{j}] ({frequencies[j]:g} Hz) are"
        f" {gaps[closest]:g} Hz apart, closer than min_frequency_separation = {separation:g} Hz:"
        " a camera cannot tell their tones apart"
    )
