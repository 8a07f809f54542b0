"""`python -m tamodel` runs the command line."""

from tamodel.cli import run_and_exit

run_and_exit()
