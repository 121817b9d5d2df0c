"""`python -m vlcpose.jit.precompile`, as setup.py and the docs of before run the package's compile:
runs `vlcpose.precompile` with the same arguments. The compile drives every stage, so it sits at
the package's root, above them; this package keeps what compiled code itself needs (its flags
and its cache)."""

import runpy

if __name__ == "__main__":
    runpy.run_module("vlcpose.precompile", run_name="__main__", alter_sys=True)
