"""`python -m rig_suite ARGS` is `rig ARGS`."""

import sys

from rig_suite.cli import main

sys.exit(main())
