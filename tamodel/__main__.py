"""`python -m tamodel` runs the command line."""

import sys

from tamodel.cli import main

sys.exit(main())
