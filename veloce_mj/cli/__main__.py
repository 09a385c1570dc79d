import sys

from veloce_mj.cli import main

sys.exit(main())
