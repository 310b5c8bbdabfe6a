"""``python -m uav_dispatch`` runs the ``uav-dispatch`` command line."""

import sys

from uav_dispatch.cli import main

sys.exit(main())
