"""sweeps: the paper's study (S0-S4) and its extensions, composed from the
simulator (glider_jax) and the TD3 agents (agents); command line glider-sweep."""
