"""`python -m pierpath`: the command line."""

from pierpath.app.cli import main

raise SystemExit(main())
