"""The names modules had before the package was laid out by stage still import (vlcpose._moved):
the same module, with a DeprecationWarning naming its new place; importing vlcpose warns of
nothing, and `python -m vlcpose.precompile` still runs the build's compile."""

import importlib
import subprocess
import sys

import pytest

from vlcpose._moved import MOVED


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_name_imports_the_moved_module_with_a_warning(old):
    new = importlib.import_module(f"vlcpose.{MOVED[old]}")
    sys.modules.pop(f"vlcpose.{old}", None)
    with pytest.warns(DeprecationWarning, match=f"vlcpose.{MOVED[old]}"):
        moved = importlib.import_module(f"vlcpose.{old}")
    assert moved is new and moved.__spec__.name == new.__name__


def test_importing_the_package_warns_of_nothing_and_the_old_compile_command_runs():
    code = "import vlcpose, vlcpose.io, vlcpose.cli, vlcpose.vision"
    subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code], check=True)
    for module in ("vlcpose.precompile", "vlcpose.jit.precompile"):
        run = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True)
        assert run.returncode == 0 and "python -m vlcpose.precompile" in run.stdout, run.stderr


def test_a_moved_module_is_an_attribute_of_the_package_by_its_old_name_too():
    import vlcpose
    from vlcpose.model import rotation

    # As a process that never imported the old name has it (another test here may have).
    vars(vlcpose).pop("rotation", None)
    sys.modules.pop("vlcpose.rotation", None)
    with pytest.warns(DeprecationWarning, match="vlcpose.model.rotation"):
        assert vlcpose.rotation is rotation
    with pytest.raises(AttributeError, match="no_such_module"):
        vlcpose.no_such_module  # noqa: B018


def test_names_imported_from_an_old_module_of_before_still_import():
    import vlcpose

    vars(vlcpose).pop("solving", None)
    sys.modules.pop("vlcpose.solving", None)
    with pytest.warns(DeprecationWarning):
        from vlcpose.solving import PoseResult, solve, solve_points
    assert (solve, solve_points, PoseResult) == (vlcpose.solve, vlcpose.solve_points, vlcpose.PoseResult)
