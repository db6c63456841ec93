"""``python -m localshade`` — same as the ``localshade`` command."""
from .cli import entry

entry()
