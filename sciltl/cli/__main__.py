"""``python -m sciltl.cli``: the same as ``sciltlc``."""
import sys

from sciltl.cli import main

sys.exit(main())
