"""One module per subcommand.

Each module defines ``NAME`` (the subcommand), optionally ``GROUP`` (e.g. ``"stimuli"`` for
``vrc stimuli NAME``), ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``.
The dispatcher in :mod:`vrc.cli` finds them by themselves, so adding a command never touches
another command's file.
"""
