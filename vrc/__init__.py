"""The ``vrc`` command line: one entry point dispatching to one small module per command."""
