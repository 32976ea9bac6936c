"""The simulator: encoders, EIUs, ACU, antenna and sky, speaking the ICD.

Its physics is its own: nothing here imports :mod:`drivers`, so that a bug in
the driver cannot hide behind the same bug in the simulator.
"""
