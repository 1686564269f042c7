"""`python -m hexarotor` is the `hexarotor` command."""

import sys

from hexarotor.cli import main

sys.exit(main())
