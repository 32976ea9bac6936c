"""The bench: the simulator and the daemon's loop wired together, the whole
job run on the simulator's clock. The one place (with ``baldwin sim``) that
imports both drivers/ and hil/."""
