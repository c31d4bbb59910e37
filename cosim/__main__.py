"""``python -m cosim`` is the ``quadcosim`` command."""

import sys

from cosim.cli import main

sys.exit(main())
