"""``python -m sb3_primitives`` runs the ``sb3-primitives`` command (see :mod:`sb3_primitives.cli`)."""

import sys

from sb3_primitives.cli import main

sys.exit(main())
