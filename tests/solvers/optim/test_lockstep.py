"""The batch solver's lanes (`solvers/lockstep.py`): a scene's result does not depend on which
lane it ran on, on what ran beside it, or on the batch's size."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vlcpose
from vlcpose import precompile
from vlcpose.jit import cache as jit_cache
from vlcpose.sim import observe, random_scenes, table2_luminaire
from vlcpose.solvers.optim import lanes

_FIELDS = ("status", "reprojection_rms", "covariance")


def _hard_batch(n, seed):
    """Noisy scenes of a small tilted luminaire, where many are ambiguous or uncertain and
    refinements meet known minima; the first scene degenerate (all four points equal)."""
    lum = table2_luminaire(0.2, 40.0)
    s = random_scenes(n, luminaire=lum, seed=seed)
    pixels = observe(s.pixels, 4.0, 1, seed=seed + 1)
    pixels[0] = pixels[0, 0]
    return s.camera, lum, pixels


def _assert_same_rows(a, b, rows_a, rows_b, context):
    """Bit for bit: every lane runs the same instructions, so no rounding may differ."""
    for name in _FIELDS:
        np.testing.assert_array_equal(getattr(a, name)[rows_a], getattr(b, name)[rows_b], err_msg=context)
    for pose in ("pose", "alternative"):
        for field in ("rotation", "position"):
            np.testing.assert_array_equal(
                getattr(getattr(a, pose), field)[rows_a], getattr(getattr(b, pose), field)[rows_b], err_msg=context
            )


def test_a_scene_gets_the_same_result_whatever_runs_beside_it():
    camera, lum, pixels = _hard_batch(3 * lanes.LANES + 5, seed=61)
    whole = vlcpose.solve(pixels, camera, lum, sigma_px=4.0, check_mirror=False)
    assert {"degenerate", "ambiguous", "ok", "uncertain"} <= set(whole.status)
    order = np.random.default_rng(62).permutation(len(pixels))
    shuffled = vlcpose.solve(pixels[order], camera, lum, sigma_px=4.0, check_mirror=False)
    _assert_same_rows(whole, shuffled, order, slice(None), "shuffled batch")
    start = 0
    for size in (1, 2, lanes.LANES - 1, lanes.LANES, lanes.LANES + 1, 7):
        part = vlcpose.solve(pixels[start : start + size], camera, lum, sigma_px=4.0, check_mirror=False)
        _assert_same_rows(whole, part, slice(start, start + size), slice(None), f"rows {start}..{start + size}")
        start += size


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), repeats=st.integers(2, 3 * lanes.LANES))
def test_copies_of_one_scene_on_every_lane_agree(seed, repeats):
    # The copies reach the lanes at different moments of the other lanes' refinements; a
    # degenerate scene among them takes no lane.
    camera, lum, pixels = _hard_batch(2, seed=seed)
    batch = np.repeat(pixels[1:], repeats, axis=0)
    batch[repeats // 2] = pixels[0]
    copies = [i for i in range(repeats) if i != repeats // 2]
    result = vlcpose.solve(batch, camera, lum, sigma_px=4.0, check_mirror=False)
    assert result.status[repeats // 2] == "degenerate"
    for i in copies[1:]:
        _assert_same_rows(result, result, slice(copies[0], copies[0] + 1), slice(i, i + 1), f"seed {seed}, copy {i}")


def test_the_batch_agrees_with_single_scenes_on_a_distorted_camera():
    # The lens model runs inside the lanes too.
    camera = vlcpose.Camera(800, 790, 330, 235, 640, 480, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(40, camera=camera, luminaire=lum, seed=63)
    pixels = observe(s.pixels, 1.0, 1, seed=64)
    batch = vlcpose.solve(pixels, camera, lum, sigma_px=1.0)
    assert batch.ok.mean() > 0.9
    for i in range(len(pixels)):
        one = vlcpose.solve(pixels[i], camera, lum, sigma_px=1.0)
        assert one.status == batch.status[i], f"scene {i}"
        np.testing.assert_allclose(one.pose.position, batch.pose.position[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(one.pose.rotation, batch.pose.rotation[i], rtol=1e-12, atol=1e-12)
        assert one.reprojection_rms == pytest.approx(batch.reprojection_rms[i], rel=1e-9, abs=1e-12)


@pytest.mark.slow
def test_every_scene_of_a_large_hard_batch_agrees_with_its_single_call():
    # bench_accuracy's hardest condition. Some refinements here run long enough for the other
    # lanes to take a whole ring of blocks of new scenes, so their scene's starts are moved out
    # of their block (`_free_block`) before it takes new ones; without the move, one scene of
    # these ends elsewhere and another changes status.
    lum = table2_luminaire(0.2, 40.0)
    s = random_scenes(20_000, luminaire=lum, seed=11)
    pixels = observe(s.pixels, 4.0, 20, seed=12)
    sigma = 4.0 / np.sqrt(20)
    batch = vlcpose.solve(pixels, s.camera, lum, sigma_px=sigma, check_mirror=False)
    for i in range(len(pixels)):
        one = vlcpose.solve(pixels[i], s.camera, lum, sigma_px=sigma, check_mirror=False)
        assert one.status == batch.status[i], f"seed 11, scene {i}"
        np.testing.assert_allclose(
            one.pose.position, batch.pose.position[i], rtol=0, atol=1e-9, err_msg=f"seed 11, scene {i}"
        )


# The batch solver's `precompile.solve_reference` in a fresh process that imports vlcpose from
# the folder given first, and the reference the compiling process kept, both saved to the file
# given second.
_FRESH_PROCESS = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import vlcpose
from vlcpose import precompile
assert vlcpose.__file__.startswith(sys.argv[1])
reference = precompile.reference_path()
assert reference is not None and reference.is_file(), (
    f"no {reference}: the lanes were not compiled by vlcpose.jit.precompile"
)
np.savez(sys.argv[2], **{f"loaded_{k}": v for k, v in precompile.solve_reference().items()},
         **{f"compiled_{k}": v for k, v in np.load(reference).items()})
"""


def test_a_batch_has_the_same_bits_where_it_was_compiled_and_where_it_was_loaded_from_the_cache(tmp_path):
    """`lockstep._load_step`: the process that compiled the batch solver's lanes
    (`vlcpose.jit.precompile`, which kept its results on a hard batch) and a later one that loads
    them from the cache run the same machine code. The installed package was compiled by its
    build; a package without that reference (a source tree) is copied, and its lanes compiled in
    the copy, the rest of its cache kept, as the build compiles them."""
    package = jit_cache.PACKAGE.parent
    if not (
        jit_cache.cache_folder(jit_cache.PACKAGE / "solvers" / "optim" / "lockstep.py") / precompile.REFERENCE
    ).is_file():
        package = tmp_path / "copy"
        shutil.copytree(jit_cache.PACKAGE, package / "vlcpose")
        for path in (package / "vlcpose" / "solvers" / "optim" / "__pycache__").glob("lockstep.*.nb[ic]"):
            path.unlink()
        env = dict(os.environ, PYTHONPATH=str(package), NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
        subprocess.run([sys.executable, "-m", "vlcpose.jit.precompile", "--task", "batch"], env=env, check=True)
    subprocess.run([sys.executable, "-c", _FRESH_PROCESS, str(package), str(tmp_path / "runs")], check=True)
    runs = np.load(tmp_path / "runs.npz")
    assert {"ok", "ambiguous"} <= set(runs["compiled_status"])
    np.testing.assert_array_equal(runs["compiled_pixels"], runs["loaded_pixels"], err_msg="the inputs differ")
    for field in ("rotation", "position", "alternative", "covariance", "status"):
        np.testing.assert_array_equal(runs["compiled_" + field], runs["loaded_" + field], err_msg=field)
