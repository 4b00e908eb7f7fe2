"""``python -m rnnctl`` is the ``rnnctl`` command."""

from rnnctl.cli import main

raise SystemExit(main())
