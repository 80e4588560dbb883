"""``python -m smcsim.cli``: the command line (``smcsim`` adds its Ctrl-C handling)."""

import sys

from smcsim.cli import main

sys.exit(main())
