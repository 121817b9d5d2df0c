"""`python -m vlcpose.cli` runs the command line as `vlcpose` does."""

import sys

from .commands import main

sys.exit(main())
