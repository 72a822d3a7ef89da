"""``python -m lfd_torch.data`` runs the ``lfd-data`` CLI."""

from lfd_torch.data.cli import main

raise SystemExit(main())
