"""sweeps: the paper's study (S0-S4) and its extensions, composed from the
simulator (glider_jax) and the TD3 agents (agents); command line glider-sweep.

Rooms, in the order of the flow: cli/ (the command line) -> study.py (the stages
in order) -> stages/ (train, fly, mask, select, optimum, pilot) -> storage/ (what a
run keeps on disk); analysis/ reads the results back. spec.py says what is
trained and flown; distributed.py spreads the agents over the devices.

For Python: ``sweeps.load_agents(run_dir)`` -> (policy batch, agent table),
``sweeps.agent_env(run_dir)`` (the env they fly in) and
``sweeps.flight_params(table, start, **env_fields)`` (each agent's own cues).
"""

__all__ = ["agent_env", "flight_params", "load_agents"]


def __getattr__(name: str):
    """load_agents, agent_env and flight_params, imported on first use (they pull
    in JAX)."""
    if name in __all__:
        from sweeps import saved

        return getattr(saved, name)
    raise AttributeError(f"module 'sweeps' has no attribute {name!r}")
