"""``python -m smcsim``: the ``smcsim`` command."""

import sys

from smcsim._entry import main

sys.exit(main())
