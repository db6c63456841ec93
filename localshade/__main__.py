"""``python -m localshade`` — same as the ``localshade`` command."""
import sys

try:
    from localshade.cli import entry
except KeyboardInterrupt:  # Ctrl-C while Python imports the command itself
    print("localshade: interrupted", file=sys.stderr)
    sys.exit(130)

entry()
