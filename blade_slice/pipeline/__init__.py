"""The command line, bake and batch."""
