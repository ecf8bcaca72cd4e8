"""sweeps: the paper's study (S0-S4) and its extensions, composed from the
simulator (glider_jax) and the TD3 agents (agents); command line glider-sweep.

Rooms, in the order of the flow: cli/ (the command line) -> study.py (the stages
in order) -> stages/ (train, fly, mask, select, optimum, pilot) -> storage/ (what a
run keeps on disk); analysis/ reads the results back. spec.py says what is
trained and flown; distributed.py spreads the agents over the devices.
"""
