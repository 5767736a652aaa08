import sys

from jaxseep.cli import main

sys.exit(main())
