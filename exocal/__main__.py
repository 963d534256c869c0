"""``python -m exocal``: the ``exocal`` command (its entry module sets the early start-up, e.g. the OpenBLAS
thread count, before numpy loads)."""

from exocal.cli.app import main

main()
