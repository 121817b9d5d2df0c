"""`python -m vlcpose.precompile`, as the package's compile was run before it moved to
`vlcpose.jit.precompile` (issue 37): runs that, with the same arguments."""

import runpy

if __name__ == "__main__":
    runpy.run_module("vlcpose.jit.precompile", run_name="__main__", alter_sys=True)
