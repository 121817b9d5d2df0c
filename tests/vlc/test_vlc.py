"""The VLC link (vlc/): frame format, encoder, receiver, transmitter search, rolling shutter, C firmware."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, reject
from hypothesis import strategies as st

import vlcpose
from vlcpose.errors import LuminaireError, VlcError
from vlcpose.vlc import FRAME_CHIPS, decode, decode_rolling_shutter, encode, find_transmitter, rolling_shutter_frames
from vlcpose.vlc.channel import stream, whole_frames
from vlcpose.vlc.frame import FRAME_BITS, PAYLOAD_BITS, crc32c_bits, crc_ok, frame_bits, parse

ROOT = Path(__file__).resolve().parents[2]
VECTORS = sorted((ROOT / "tests" / "vectors").glob("*.json"))
EXPERIMENT = vlcpose.Luminaire(np.array([[0, 0, 1750], [0, 400, 1750], [400, 400, 1750], [400, 0, 1750]]) / 1000)


@st.composite
def luminaires_mm(draw):
    """Random parallelograms on the millimetre grid anywhere a large building puts them."""
    coordinate, edge = st.integers(-2_000_000, 2_000_000), st.integers(-8191, 8191)
    p1 = np.array(draw(st.tuples(coordinate, coordinate, coordinate)))
    e2 = np.array(draw(st.tuples(edge, edge, edge)))
    e4 = np.array(draw(st.tuples(edge, edge, edge)))
    assume(np.linalg.norm(np.cross(e2, e4)) > 1e5 and min(np.linalg.norm(e2), np.linalg.norm(e4)) > 50)
    return np.stack((p1, p1 + e2, p1 + e2 + e4, p1 + e4))


@given(luminaires_mm(), st.integers(0, 65535))
def test_frame_round_trips_any_parallelogram(vertices_mm, luminaire_id):
    try:
        luminaire = vlcpose.Luminaire(vertices_mm / 1000.0)
    except LuminaireError:
        reject()  # a sliver: no receiver would accept it, so no sender may broadcast it
    chips = encode(luminaire, luminaire_id)
    assert chips.shape == (FRAME_CHIPS,) and chips.dtype == np.uint8 and FRAME_CHIPS <= 450
    bits = frame_bits(luminaire, luminaire_id)
    assert crc_ok(bits[None])[0]
    decoded_id, decoded = parse(bits)
    assert decoded_id == luminaire_id
    np.testing.assert_allclose(decoded.vertices_world, luminaire.vertices_world, atol=1e-9)


def test_a_luminaire_no_receiver_accepts_is_not_encoded():
    # Valid at the sender's 1 cm tolerance, but a sliver at the receiver's default (14 mm here,
    # 0.2 % of the 7 m diagonal): broadcasting it would give receivers nothing.
    edges = np.array([[0, 0, 0], [2222, 0, 0], [7072, 1, 45], [4850, 1, 45]]) / 1000.0
    sliver = vlcpose.Luminaire(edges + (1.0, 2.0, 3.0), tolerance=0.01)
    with pytest.raises(VlcError, match="luminaire: a receiver would refuse it"):
        encode(sliver)


def test_coordinates_round_to_the_millimetre():
    lum = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0), 13.0)
    _, decoded = parse(frame_bits(lum, 3))
    assert np.abs(decoded.vertices_world - lum.vertices_world).max() <= 0.001


def test_every_single_bit_error_is_rejected():
    bits = frame_bits(EXPERIMENT, 1)
    flipped = np.repeat(bits[None], FRAME_BITS, axis=0)
    flipped[np.arange(FRAME_BITS), np.arange(FRAME_BITS)] ^= 1
    assert not crc_ok(flipped).any()


def test_random_windows_are_never_accepted():
    rng = np.random.default_rng(1)
    windows = rng.integers(0, 2, (200_000, FRAME_BITS), dtype=np.uint8)
    assert not crc_ok(windows).any()


def test_vectorised_crc_matches_the_bitwise_reference():
    rng = np.random.default_rng(2)
    frames = []
    for payload in rng.integers(0, 2, (50, PAYLOAD_BITS), dtype=np.uint8):
        payload[:4] = (0, 0, 0, 1)  # version 1, so that only the CRC decides
        crc = crc32c_bits(payload.tolist())
        frames.append(np.concatenate((payload, [(crc >> (31 - k)) & 1 for k in range(32)])))
    frames = np.array(frames, dtype=np.uint8)
    assert crc_ok(frames).all()
    frames[:, -1] ^= 1
    assert not crc_ok(frames).any()


def test_crc_is_the_standard_crc32c():
    # The published check value of CRC-32C over the bytes "123456789" is 0xE3069283 for its
    # usual reflected form. Feeding each byte LSB first to our MSB-first register and reversing
    # the 32-bit result is the same computation, so it must give that value.
    bits = [(byte >> k) & 1 for byte in b"123456789" for k in range(8)]
    value = crc32c_bits(bits)
    assert int(f"{value:032b}"[::-1], 2) == 0xE3069283


@pytest.mark.parametrize("path", VECTORS, ids=[p.stem for p in VECTORS])
def test_shared_vectors_in_python(path):
    vector = json.loads(path.read_text())
    luminaire = vlcpose.Luminaire(np.array(vector["vertices_mm"]) / 1000.0, tolerance=0.05)
    assert "".join(map(str, encode(luminaire, vector["luminaire_id"]))) == vector["chips"]


def test_shared_vectors_in_c(tmp_path):
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler on this machine")
    binary = tmp_path / "test_vectors"
    subprocess.run(
        [
            compiler,
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
            str(ROOT / "firmware" / "vlc_frame.c"),
            str(ROOT / "firmware" / "test_vectors.c"),
            "-o",
            str(binary),
        ],
        check=True,
    )
    run = subprocess.run([str(binary), *map(str, VECTORS)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert f"{len(VECTORS)} passed, 0 failed" in run.stdout


def test_worked_example_in_the_docs_matches():
    doc = (ROOT / "docs" / "vlc-frame.md").read_text()
    block = doc.split("The 412 chips (SFD, then two chips per bit):\n\n```\n")[1].split("```")[0]
    assert block.replace("\n", "") == "".join(map(str, encode(EXPERIMENT, 1)))


def test_encode_rejects_what_the_frame_cannot_carry():
    far = vlcpose.Luminaire.rectangle(1.0, 1.0, (3000.0, 0.0, 3.0))
    with pytest.raises(VlcError, match="P1"):
        encode(far)
    huge = vlcpose.Luminaire.rectangle(9.0, 1.0, (0.0, 0.0, 3.0))
    with pytest.raises(VlcError, match="P2 - P1|P4 - P1"):
        encode(huge)
    with pytest.raises(VlcError, match="luminaire_id"):
        encode(EXPERIMENT, 70000)
    with pytest.raises(VlcError, match="Luminaire"):
        encode(np.zeros((4, 3)))


@pytest.mark.parametrize("samples_per_chip", [2.0, 2.37, 3.0, 4.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_decode_under_all_the_impairments(samples_per_chip, seed):
    rng = np.random.default_rng(100 + seed)
    clock_error = rng.uniform(-0.02, 0.02)
    chip_rate = 1500.0 / samples_per_chip
    x, t, start = stream(
        encode(EXPERIMENT, 1),
        chip_rate,
        1500.0,
        4.0,
        seed,
        snr_db=10.0,
        clock_error=clock_error,
        exposure=rng.uniform(0.2, 1.0) / 1500.0,
        drop_rate=0.01,
        drift=0.3,
    )
    packets = decode(x, t, chip_rate)
    assert len(packets) >= whole_frames(start, chip_rate * (1 + clock_error), t)
    for packet in packets:
        assert packet.luminaire_id == 1
        np.testing.assert_allclose(packet.luminaire.vertices_world, EXPERIMENT.vertices_world, atol=1e-12)
    times = np.array([p.time for p in packets])
    period = FRAME_CHIPS / (chip_rate * (1 + clock_error))
    np.testing.assert_allclose(np.diff(times), period, atol=0.5 / chip_rate)


def test_truncated_and_concatenated_streams():
    chip_rate = 750.0
    x, t, start = stream(encode(EXPERIMENT, 1), chip_rate, 1500.0, 3.0, 5, snr_db=15.0)
    other = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0))
    y, u, _ = stream(encode(other, 2), chip_rate, 1500.0, 3.0, 6, snr_db=15.0)
    # Concatenated: the second stream follows the first after a gap.
    joined = decode(np.concatenate((x, y)), np.concatenate((t, u + t[-1] + 0.1)), chip_rate)
    assert {p.luminaire_id for p in joined} == {1, 2}
    assert all(p.time < t[-1] for p in joined if p.luminaire_id == 1)
    # Truncated inside a frame: the cut frame is not reported, the complete ones are.
    period = FRAME_CHIPS / chip_rate
    cut = t < start + period * (np.ceil((t[0] - start) / period) + 1.5)
    truncated = decode(x[cut], t[cut], chip_rate)
    assert len(truncated) == whole_frames(start, chip_rate, t[cut])
    assert decode(x[:100], t[:100], chip_rate) == []


def test_noise_and_steady_light_decode_to_nothing():
    rng = np.random.default_rng(7)
    t = np.arange(30_000) / 1500.0
    assert decode(rng.normal(0, 1, t.size), t, 750.0) == []
    assert decode(np.full(t.size, 3.0), t, 750.0) == []
    random_chips = rng.integers(0, 2, 50_000).astype(np.uint8)
    x, u, _ = stream(random_chips, 750.0, 1500.0, 20.0, 8, snr_db=20.0)
    assert decode(x, u, 750.0) == []


def test_decode_checks_its_arguments():
    with pytest.raises(VlcError, match="increasing"):
        decode([1.0, 2.0, 3.0], [0.0, 0.2, 0.1], 750.0)
    with pytest.raises(VlcError, match="one length"):
        decode([1.0, 2.0], [0.0], 750.0)
    with pytest.raises(VlcError, match="finite"):
        decode([1.0, np.nan], [0.0, 1.0], 750.0)
    with pytest.raises(vlcpose.VlcposeError, match="chip_rate"):
        decode([1.0, 2.0], [0.0, 1.0], -1.0)


def test_find_transmitter_picks_the_modulated_blob():
    x, _, _ = stream(encode(EXPERIMENT, 1), 750.0, 1500.0, 2.0, 9, snr_db=10.0, ambient=3.0)
    rng = np.random.default_rng(10)
    steady = [5.0 + rng.normal(0, 0.05, x.size) for _ in range(3)]
    tracks = steady[:2] + [x] + steady[2:]
    assert find_transmitter(tracks) == 2
    with pytest.raises(VlcError, match="stands out"):
        find_transmitter(steady)
    with pytest.raises(VlcError):
        find_transmitter([])


def test_rolling_shutter_bands_decode():
    chips = encode(EXPERIMENT, 4)
    row_time, chip_rate = 10e-6, 30_000.0
    images, times = rolling_shutter_frames(
        chips, chip_rate, row_time, 2000, 64, (0, 2000, 16, 48), 0.021, 8, seed=11, snr_db=15.0
    )
    # The bands: consecutive rows of one chip are alike, a chip boundary flips them.
    packets = decode_rolling_shutter(images, times, row_time, chip_rate)
    assert packets and all(p.luminaire_id == 4 for p in packets)
    np.testing.assert_allclose(packets[0].luminaire.vertices_world, EXPERIMENT.vertices_world, atol=1e-12)
    assert decode_rolling_shutter(images, times, row_time, chip_rate, panel=(0, 2000, 16, 48))
