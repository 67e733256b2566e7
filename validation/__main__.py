"""``python -m validation simulate|verdict|report ...`` (validation.cli)."""
import sys

from .cli import main

sys.exit(main())
