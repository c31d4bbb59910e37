"""``python -m quadcosim.cosim`` is the ``quadcosim`` command (so is ``python -m quadcosim``)."""

import sys

from quadcosim.cosim.cli.main import main

sys.exit(main())
