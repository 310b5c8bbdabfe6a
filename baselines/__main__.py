"""``python -m baselines`` runs the ``uav-dispatch`` command line."""

import sys

from baselines.cli import main

sys.exit(main())
