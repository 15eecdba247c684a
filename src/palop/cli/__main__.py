"""`python -m palop.cli`: the console entry point."""

from . import main

main()
