"""Site maps (site.py): YAML and JSON files, the Python constructor, and every malformed case."""

import json

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

import vlcpose
from vlcpose import Luminaire, Site, SiteError
from vlcpose.model.site import DEFAULT_MIN_FREQUENCY_SEPARATION

# The Luxapose rig (issue 26): five tone LEDs at 2.46 m, the corners of a 0.7112 x 0.7366 m
# rectangle and its centre, and a VLC luminaire beside them.
RIG_YAML = """\
# metres, world frame, Z up
luminaires:
  - id: 7
    vertices: [[2.0, 0.0, 2.46], [2.0, 0.4, 2.46], [2.4, 0.4, 2.46], [2.4, 0.0, 2.46]]
beacons:
  - frequency: 2000
    position: [0.0, 0.0, 2.46]
  - frequency: 2500
    position: [0.7112, 0.0, 2.46]
  - frequency: 3000
    position: [0.7112, 0.7366, 2.46]
  - frequency: 3500
    position: [0.0, 0.7366, 2.46]
  - frequency: 4000.0
    position: [0.3556, 0.3683, 2.46]
"""

RIG_JSON = """{
  "luminaires": [{"id": 7, "vertices": [[2.0, 0.0, 2.46], [2.0, 0.4, 2.46], [2.4, 0.4, 2.46], [2.4, 0.0, 2.46]]}],
  "beacons": [
    {"frequency": 2000, "position": [0.0, 0.0, 2.46]},
    {"frequency": 2500, "position": [0.7112, 0.0, 2.46]},
    {"frequency": 3000, "position": [0.7112, 0.7366, 2.46]},
    {"frequency": 3500, "position": [0.0, 0.7366, 2.46]},
    {"frequency": 4000.0, "position": [0.3556, 0.3683, 2.46]}
  ]
}
"""

SQUARE = "[[0, 0, 3], [0, 1, 3], [1, 1, 3], [1, 0, 3]]"


def test_yaml_and_json_files_agree_and_land_in_the_fields(tmp_path):
    (tmp_path / "rig.yaml").write_text(RIG_YAML)
    (tmp_path / "rig.json").write_text(RIG_JSON)
    site = Site.load(tmp_path / "rig.yaml")
    assert site == Site.load(tmp_path / "rig.json")
    assert list(site.luminaires) == [7]
    np.testing.assert_array_equal(site.luminaires[7].vertices_world[2], [2.4, 0.4, 2.46])
    np.testing.assert_array_equal(site.beacon_frequencies, [2000, 2500, 3000, 3500, 4000])
    assert site.beacon_positions.shape == (5, 3) and site.beacon_positions[4].tolist() == [0.3556, 0.3683, 2.46]
    assert site.min_frequency_separation == DEFAULT_MIN_FREQUENCY_SEPARATION
    with pytest.raises(ValueError):
        site.beacon_frequencies[0] = 1.0  # read-only
    with pytest.raises(ValueError):
        site.beacon_positions[0, 0] = 1.0  # read-only
    with pytest.raises(TypeError):
        site.luminaires[8] = site.luminaires[7]  # read-only


def test_either_section_alone_or_null_makes_a_site(tmp_path):
    (tmp_path / "beacons.yml").write_text("luminaires:\nbeacons:\n  - {frequency: 1000, position: [0, 0, 3]}\n")
    site = Site.load(tmp_path / "beacons.yml")
    assert dict(site.luminaires) == {} and site.beacon_frequencies.tolist() == [1000.0]
    (tmp_path / "luminaires.yml").write_text(f"luminaires:\n  - id: 0\n    vertices: {SQUARE}\n")
    site = Site.load(tmp_path / "luminaires.yml")
    assert list(site.luminaires) == [0] and site.beacon_frequencies.shape == (0,)
    assert site.beacon_positions.shape == (0, 3)


def _beacons(*frequencies):
    return "beacons:\n" + "".join(f"  - {{frequency: {f}, position: [{k}, 0, 3]}}\n" for k, f in enumerate(frequencies))


MALFORMED = [
    ("site.yaml", "luminaires: [\n", r"is not valid YAML: line 2, column 1"),
    ("site.json", '{"luminaires": [', "is not valid JSON"),
    ("site.yaml", "- 1\n- 2\n", "must hold a mapping .* got list"),
    ("site.yaml", "", "must hold a mapping .* got NoneType"),
    ("site.yaml", "beacon:\n  - {frequency: 1000, position: [0, 0, 3]}\n", r"unknown key\(s\) beacon:"),
    ("site.yaml", "{}", "a site needs at least one luminaire or beacon"),
    ("site.yaml", "luminaires: []\nbeacons: []\n", "it has neither"),
    ("site.yaml", "beacons: {frequency: 1000, position: [0, 0, 3]}\n", "beacons must be a list of entries, got dict"),
    ("site.yaml", "beacons: [2000]\n", r"beacons\[0\] must be a mapping with frequency and position, got int"),
    ("site.yaml", "luminaires:\n  - {id: 1}\n", r"luminaires\[0\] lacks vertices"),
    (
        "site.yaml",
        "beacons:\n  - {frequency: 1, position: [0, 0, 3], colour: red}\n",
        r"beacons\[0\]: unknown key\(s\) colour",
    ),
    (
        "site.yaml",
        f"luminaires:\n  - {{id: 70000, vertices: {SQUARE}}}\n",
        r"luminaires\[0\]: luminaire_id must be an integer in \[0, 65535\], got 70000",
    ),
    ("site.yaml", f"luminaires:\n  - {{id: seven, vertices: {SQUARE}}}\n", r"luminaires\[0\]: luminaire_id"),
    ("site.yaml", f"luminaires:\n  - {{id: 7.0, vertices: {SQUARE}}}\n", r"luminaires\[0\]: luminaire_id"),
    (
        "site.yaml",
        f"luminaires:\n  - {{id: 7, vertices: {SQUARE}}}\n  - {{id: 7, vertices: {SQUARE}}}\n",
        r"luminaires\[1\]: id 7 is already taken",
    ),
    (
        "site.yaml",
        "luminaires:\n  - {id: 1, vertices: [[0, 0, 3], [0, 1, 3], [1, 1, 3]]}\n",
        r"luminaires\[0\]: vertices_world must have shape \(4, 3\)",
    ),
    (
        "site.yaml",
        "luminaires:\n  - {id: 1, vertices: [[0, 0, 3], [0, 1, 3], [1, 1, 3], [2, 0, 3]]}\n",
        r"luminaires\[0\]: vertices_world is not a parallelogram",
    ),
    (
        "site.yaml",
        "luminaires:\n  - {id: 1, vertices: [[0, 0, 3], [0, 1, 3], [1, 1, .nan], [1, 0, 3]]}\n",
        r"luminaires\[0\]: vertices_world must be finite",
    ),
    ("site.yaml", _beacons(1000, ".nan"), r"beacons\[1\]: frequency must be a finite positive number, got nan"),
    ("site.yaml", _beacons(1000, ".inf"), r"beacons\[1\]: frequency must be a finite positive number, got inf"),
    ("site.yaml", _beacons(1000, -2000), r"beacons\[1\]: frequency must be a finite positive number, got -2000"),
    ("site.yaml", _beacons(1000, 0), r"beacons\[1\]: frequency must be a finite positive number, got 0"),
    ("site.yaml", _beacons(1000, "loud"), r"beacons\[1\]: frequency must be a number, got 'loud'"),
    (
        "site.yaml",
        "beacons:\n  - {frequency: 1000, position: [0, 0, 3]}\n  - {frequency: 2000, position: [1, 2]}\n",
        r"beacons\[1\]: position must have shape \(3,\), got \(2,\)",
    ),
    (
        "site.yaml",
        "beacons:\n  - {frequency: 1000, position: [0, 0, 3]}\n  - {frequency: 2000, position: [1, .inf, 3]}\n",
        r"beacons\[1\]: position must be finite",
    ),
    ("site.yaml", _beacons(2000, 2500, 2000), r"beacons\[0\] and beacons\[2\] have the same frequency, 2000 Hz"),
    (
        "site.yaml",
        _beacons(2000, 2500, 3000, 2550),
        r"beacons\[1\] \(2500 Hz\) and beacons\[3\] \(2550 Hz\) are 50 Hz apart, closer than min_frequency_separation",
    ),
]


@pytest.mark.parametrize("name, content, message", MALFORMED)
def test_a_malformed_site_file_is_refused_naming_the_file_and_the_entry(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(SiteError, match=message) as error:
        Site.load(path)
    assert str(error.value).startswith(f"site {str(path)!r}") and "\n" not in str(error.value)
    assert isinstance(error.value, vlcpose.VlcposeError) and isinstance(error.value, ValueError)


def test_missing_and_unreadable_files_are_refused(tmp_path):
    with pytest.raises(SiteError, match="does not exist"):
        Site.load(tmp_path / "none.yaml")
    (tmp_path / "binary.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(SiteError, match="cannot be read as UTF-8 text"):
        Site.load(tmp_path / "binary.yaml")


def test_the_frequency_separation_is_an_explicit_argument(tmp_path):
    path = tmp_path / "close.yaml"
    path.write_text(_beacons(2000, 2060))
    with pytest.raises(SiteError, match="60 Hz apart, closer than min_frequency_separation = 100 Hz"):
        Site.load(path)
    assert Site.load(path, min_frequency_separation=50).min_frequency_separation == 50.0
    # Exactly the separation apart is far enough.
    assert Site.load(path, min_frequency_separation=60).min_frequency_separation == 60.0
    with pytest.raises(SiteError, match="60 Hz apart, closer than min_frequency_separation = 500 Hz"):
        Site.from_dict(yaml.safe_load(_beacons(2000, 2060)), min_frequency_separation=500)
    for bad in (0, -1, np.nan, "wide"):
        with pytest.raises(SiteError, match="min_frequency_separation"):
            Site.load(path, min_frequency_separation=bad)


def test_the_python_constructor_validates_and_names_its_entries():
    luminaire = Luminaire.rectangle(0.4, 0.4, (1.0, 1.0, 3.0))
    by_mapping = Site({3: luminaire}, [2000.0], [[0.0, 0.0, 3.0]])
    by_pairs = Site([(3, luminaire.vertices_world)], np.array([2000]), np.array([[0, 0, 3]]))
    assert by_mapping == by_pairs and by_mapping != Site({4: luminaire}, [2000.0], [[0.0, 0.0, 3.0]])
    assert by_mapping != Site({3: luminaire}, [2000.0], [[0.0, 0.0, 3.0]], min_frequency_separation=10)
    cases = [
        (dict(luminaires={70000: luminaire}), r"luminaires\[70000\]: luminaire_id must be an integer"),
        (dict(luminaires={True: luminaire}), r"luminaires\[True\]: luminaire_id must be an integer"),
        (dict(luminaires=[(1, luminaire), (1, luminaire)]), r"luminaires\[1\]: id 1 is already taken"),
        (dict(luminaires=[(1, luminaire, 2)]), r"luminaires\[0\] must be an \(id, Luminaire\) pair"),
        (dict(luminaires=5), r"luminaires must be a mapping \{id: Luminaire\} or \(id, Luminaire\) pairs"),
        (dict(luminaires={1: np.zeros((4, 3))}), r"luminaires\[1\]: vertices_world: edge 1"),
        (dict(beacon_frequencies=[2000.0], beacon_positions=[]), "holds 1 values and beacon_positions 0"),
        (dict(beacon_frequencies=2000.0, beacon_positions=[[0, 0, 3]]), "must be sequences"),
        (
            dict(beacon_frequencies=[2000.0, 2099.0], beacon_positions=np.zeros((2, 3))),
            r"beacons\[0\] \(2000 Hz\) and beacons\[1\] \(2099 Hz\) are 99 Hz apart",
        ),
        (dict(beacon_frequencies=[np.inf], beacon_positions=[[0, 0, 3]]), r"beacons\[0\]: frequency"),
        (dict(beacon_frequencies=[1000.0], beacon_positions=[[0, 0, 3, 4]]), r"beacons\[0\]: position"),
        (dict(), "neither"),
    ]
    for kwargs, message in cases:
        with pytest.raises(SiteError, match=message):
            Site(**kwargs)
    with pytest.raises(SiteError, match=r"^site 'mine.yaml': must hold a mapping"):
        Site.from_dict([1, 2], "mine.yaml")
    with pytest.raises(SiteError, match=r"^site: beacons\[0\] lacks position"):
        Site.from_dict({"beacons": [{"frequency": 1000}]})


@st.composite
def sites(draw):
    """Random valid sites: up to three tilted rectangles with distinct ids, up to six beacons whose
    tones are at least the separation apart, in random order."""
    ids = draw(st.lists(st.integers(0, 65535), max_size=3, unique=True))
    coordinate = st.floats(-50.0, 50.0, allow_subnormal=False)
    luminaires = {}
    for luminaire_id in ids:
        center = (draw(coordinate), draw(coordinate), draw(st.floats(0.5, 10.0)))
        axis = (draw(st.floats(0.1, 1.0)), draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0)))
        luminaires[luminaire_id] = Luminaire.rectangle(
            draw(st.floats(0.1, 2.0)), draw(st.floats(0.1, 2.0)), center, draw(st.floats(-60.0, 60.0)), axis
        )
    separation = draw(st.floats(1.0, 500.0))
    gaps = draw(st.lists(st.floats(separation * 1.001, 5000.0), min_size=0 if ids else 1, max_size=6))
    frequencies = draw(st.floats(1.0, 1e4)) + np.cumsum(gaps)
    order = draw(st.permutations(range(len(gaps))))
    positions = [[draw(coordinate), draw(coordinate), draw(coordinate)] for _ in gaps]
    return Site(
        luminaires, frequencies[list(order)], np.array(positions).reshape(-1, 3), min_frequency_separation=separation
    )


@given(sites())
def test_a_site_written_to_yaml_or_json_reads_back_equal(tmp_path_factory, site):
    folder = tmp_path_factory.mktemp("sites")
    (folder / "site.yaml").write_text(yaml.safe_dump(site.to_dict()))
    (folder / "site.json").write_text(json.dumps(site.to_dict()))
    for name in ("site.yaml", "site.json"):
        assert Site.load(folder / name, min_frequency_separation=site.min_frequency_separation) == site


def test_a_maps_error_is_read_at_the_top_level_and_per_beacon_and_written_back(tmp_path):
    path = tmp_path / "site.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "position_sigma": 0.003,
                "beacons": [
                    {"frequency": 2000, "position": [0, 0, 2.5]},
                    {"frequency": 2500, "position": [1, 0, 2.5], "position_sigma": 0.02},
                ],
            }
        )
    )
    site = Site.load(path)
    assert site.position_sigma == 0.003 and site.beacon_position_sigmas.tolist() == [0.003, 0.02]
    assert Site.from_dict(site.to_dict()) == site
    assert site.with_position_sigma(0.01).beacon_position_sigmas.tolist() == [0.01, 0.01]
    # A site file without sigmas reads as an exact map and is written without them.
    plain = Site((), [2000.0], [(0, 0, 2.5)])
    assert plain.beacon_position_sigmas.tolist() == [0.0] and "position_sigma" not in plain.to_dict()


@pytest.mark.parametrize(
    "values, match",
    [
        ({"position_sigma": -1, "beacons": [{"frequency": 2000, "position": [0, 0, 2]}]}, "position_sigma"),
        ({"position_sigma": "a few mm", "beacons": [{"frequency": 2000, "position": [0, 0, 2]}]}, "position_sigma"),
        ({"beacons": [{"frequency": 2000, "position": [0, 0, 2], "position_sigma": True}]}, r"beacons\[0\]"),
    ],
)
def test_a_bad_maps_error_is_refused_naming_it(values, match):
    with pytest.raises(SiteError, match=match):
        Site.from_dict(values)
