"""Subcommands of the ``stereo-sketch`` console script that train, evaluate and show policies."""
