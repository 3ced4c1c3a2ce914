"""``python -m crane_env.cases {1,2,3,4,all} [--out DIR]`` (see :mod:`crane_env.cases.cli`)."""

import sys

from crane_env.cases.cli import main

sys.exit(main())
