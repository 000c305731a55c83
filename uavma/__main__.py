import sys

from uavma.cli import main

sys.exit(main())
