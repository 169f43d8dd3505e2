import sys

from drivectl.cli import main

sys.exit(main())
