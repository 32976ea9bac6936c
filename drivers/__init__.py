"""Everything that turns samples into positions and commands into setpoints:
transports, encoder reading, correction tables, calibration, pointing
corrections, the daemon and the CLI."""
