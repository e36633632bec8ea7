"""The ``sage`` commands, one module each; :mod:`sage.cli` only mounts them.

A module for one command has ``add_arguments(parser)`` and ``run(args) -> int`` (the pattern of
:mod:`sage.bench`); a module for a group of sub-commands (``sage config show``) has
``add_commands(subparsers)``. Modules import their heavy dependencies inside ``run``, so building the
whole parser stays fast.
"""
