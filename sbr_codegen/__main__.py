import sys

from sbr_codegen.cli import main

sys.exit(main())
