import sys

from dynid_env.cli import main

sys.exit(main())
