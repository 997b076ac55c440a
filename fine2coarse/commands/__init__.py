"""One module per `fine2coarse` sub-command: `add_arguments(parser)` and `run(args) -> int`."""
