"""``python -m experiments <name> [run|cell|report] [Hydra overrides]``: see experiments._app."""

import sys

from experiments._app import main

sys.exit(main())
