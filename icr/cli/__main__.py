"""``python -m icr.cli``: the ``icr`` command."""

import sys

from . import main

sys.exit(main())
