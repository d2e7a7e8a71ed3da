"""``python -m gear_twin.cli``: the ``gear-twin`` command."""

import sys

from . import main

sys.exit(main())
