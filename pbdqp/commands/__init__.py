"""The commands of ``pbdqp`` (:mod:`pbdqp.cli` parses and dispatches): one module per command or pair of
commands, each parsing its options into calls of the library and printing what it returns."""
