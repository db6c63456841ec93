"""``python -m localshade`` — same as the ``localshade`` command."""
from localshade.cli import entry

entry()
