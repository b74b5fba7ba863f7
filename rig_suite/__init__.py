"""The `rig` command: the composition root that gathers every package's subcommands.

It sits above every package of the suite and is the only code that may import them
all; each package owns its commands (`<package>.commands`), and this package only
collects them and turns the suite's errors into one line and an exit code.
"""
