import sys

from fomc.cli import main

sys.exit(main())
