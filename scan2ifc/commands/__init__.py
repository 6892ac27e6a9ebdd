"""One module per subcommand; see :mod:`scan2ifc.cli` for the protocol."""
