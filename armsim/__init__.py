"""Python side of the project: a co-simulation master for the two FMUs (fmpy)."""
