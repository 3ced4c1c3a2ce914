"""Train a crane operator: ``python train.py --env CraneRecover-v1 --algo ppo`` (see agents.training)."""

import sys

from agents.training import main

if __name__ == "__main__":
    sys.exit(main())
