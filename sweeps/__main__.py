"""python -m sweeps: the same as the glider-sweep command."""

import sys

from sweeps.cli import main

sys.exit(main())
