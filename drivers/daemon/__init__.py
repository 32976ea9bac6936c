"""The pointing-computer daemon: the loop, its control socket, its state."""
