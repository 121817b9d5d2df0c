"""The build step that compiles the solvers into the package as it is built (vlcpose.jit.precompile):
the metadata is in pyproject.toml."""

import os
import subprocess
import sys

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py


class BuildAndCompile(build_py):
    """Copies the package, then compiles its solvers in the copy, so that the wheel (and `pip
    install .`) carries their machine code beside their sources. An editable install runs from
    the source tree, which compiles on first use or by `python -m vlcpose.jit.precompile`."""

    def run(self):
        super().run()
        if self.editable_mode:
            return
        # pip's isolated build environment reaches its packages through PYTHONPATH too.
        path = os.pathsep.join(filter(None, (os.path.abspath(self.build_lib), os.environ.get("PYTHONPATH"))))
        env = dict(os.environ, PYTHONPATH=path)
        subprocess.run([sys.executable, "-m", "vlcpose.jit.precompile"], env=env, check=True)


class CompiledDistribution(Distribution):
    """A wheel that carries machine code is one for this platform and Python, not "any"."""

    def has_ext_modules(self):
        return True


setup(cmdclass={"build_py": BuildAndCompile}, distclass=CompiledDistribution)
