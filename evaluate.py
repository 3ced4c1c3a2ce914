"""Compare crane policies: ``python evaluate.py --env CraneRecover-v1 --policies no-action,drop-load``
(see agents.evaluation)."""

import sys

from agents.evaluation import main

if __name__ == "__main__":
    sys.exit(main())
