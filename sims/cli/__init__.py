"""The command line: one ``acnfc`` command (``main``) whose subcommands are the modules here and the
experiments' own ``main`` functions; ``common`` holds the helpers they share."""
