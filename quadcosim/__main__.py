"""``python -m quadcosim``: the command line, as the ``quadcosim`` command."""

from quadcosim.cosim.cli.main import main

raise SystemExit(main())
