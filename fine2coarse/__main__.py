import sys

from fine2coarse.cli import main

sys.exit(main())
