"""Actors (an MLP, or a GRU over the policy's window) and the fused twin critic
MLP (Flax linen).

Inputs are normalised observations (obs_dim,) and actions in [-1, 1]^action_dim.
The twin critic is one module with stacked parameters (leading axis 2, via
``nn.vmap``), so both Q heads run as one batched matmul per layer.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import flax.linen as nn
import jax
import jax.numpy as jnp

MATMUL_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16}


def _dense(width: int, matmul_dtype: str) -> nn.Dense:
    """A Dense layer with float32 params whose matmul operands are matmul_dtype.

    With "bfloat16" the inputs and kernel are rounded to bf16 for the dot, which
    accumulates and returns float32 (so bias, ReLU, tanh and losses stay float32).
    """
    if matmul_dtype == "float32":
        return nn.Dense(width)
    return nn.Dense(width, dtype=MATMUL_DTYPES[matmul_dtype],
                    param_dtype=jnp.float32,
                    dot_general=partial(jax.lax.dot_general,
                                        preferred_element_type=jnp.float32))


class MLP(nn.Module):
    """ReLU MLP with hidden widths `hidden` and `out` linear outputs."""

    hidden: Sequence[int]
    out: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden:
            x = nn.relu(_dense(width, self.matmul_dtype)(x).astype(jnp.float32))
        return _dense(self.out, self.matmul_dtype)(x).astype(jnp.float32)


class Actor(nn.Module):
    """Deterministic policy: obs (..., obs_dim) -> action (..., act_dim) in [-1, 1]."""

    hidden: Sequence[int]
    action_dim: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return jnp.tanh(MLP(self.hidden, self.action_dim, self.matmul_dtype)(obs))


def orthogonal_by_polar(key: jax.Array, shape, dtype=jnp.float32) -> jax.Array:
    """A uniformly random orthogonal matrix (Haar: the polar factor of a Gaussian
    matrix), ``shape`` (n, n), by Newton-Schulz iterations X <- (3 X - X X^T X) / 2
    from the Gaussian scaled to unit Frobenius norm (every singular value in
    (0, 1], each driven to 1), matmuls only.

    flax's default recurrent init (``orthogonal``) takes a LAPACK QR; vmapped
    over a batch of agents, jax 0.10.2's batched CPU QR (lapack_sorgqr_ffi's
    ParallelBatchMap) waited forever with every thread idle (8 GRU agents, one
    or two devices), so the GRU's recurrent kernels are drawn this way."""
    if len(shape) != 2 or shape[0] != shape[1]:
        raise ValueError(f"orthogonal_by_polar: shape = {shape}; allowed: (n, n)")
    x = jax.random.normal(key, shape, jnp.float32)
    x = x / jnp.linalg.norm(x)
    x = jax.lax.fori_loop(0, 60, lambda _, x: 1.5 * x - 0.5 * x @ x.T @ x, x)
    return x.astype(dtype)


class RecurrentActor(nn.Module):
    """A GRU over the policy's window, then an MLP head: window (..., (frames +
    1) * frame_dim + last_action_dim), newest frame first as the trainer keeps
    it (agents/td3/replay.py, window_step), -> action (..., act_dim) in [-1, 1].

    The GRU (Cho et al. 2014; flax's GRUCell, ``gru_width`` units) reads the
    frames oldest first from a zero state, so its state is rebuilt from the
    window at every step (the window is its burn-in, as in R2D2's stored
    sequences) and resets where the window does, at an episode's start (the
    first frame repeated). The last action, if the window holds one, joins the
    GRU's final state at the head's input.
    """

    hidden: Sequence[int]
    action_dim: int
    frames: int
    last_action_dim: int = 0
    gru_width: int = 64
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, window: jax.Array) -> jax.Array:
        n = self.frames + 1
        frame_dim, rest = divmod(window.shape[-1] - self.last_action_dim, n)
        if rest or frame_dim < 1:
            raise ValueError(f"RecurrentActor: a window of {window.shape[-1]} "
                             f"numbers is not {n} frames + {self.last_action_dim}")
        seq = window[..., : n * frame_dim].reshape(window.shape[:-1] + (n, frame_dim))
        cell = nn.GRUCell(features=self.gru_width,
                          recurrent_kernel_init=orthogonal_by_polar)
        state = jnp.zeros(window.shape[:-1] + (self.gru_width,), jnp.float32)
        for t in reversed(range(n)):  # oldest frame first
            state, _ = cell(state, seq[..., t, :].astype(jnp.float32))
        head = jnp.concatenate([state, window[..., n * frame_dim:]], axis=-1)
        return jnp.tanh(MLP(self.hidden, self.action_dim, self.matmul_dtype)(head))


def actor_module(actor_params: dict, window_dim: int) -> nn.Module:
    """The Actor or RecurrentActor whose shapes match ``actor_params`` (read from
    the kernels) for a window of ``window_dim`` numbers (float32 matmuls)."""
    params = actor_params["params"]
    mlp = params["MLP_0"]
    widths = [mlp[f"Dense_{i}"]["kernel"].shape[-1] for i in range(len(mlp))]
    if "GRUCell_0" not in params:
        return Actor(tuple(widths[:-1]), widths[-1])
    frame_dim, gru_width = params["GRUCell_0"]["ir"]["kernel"].shape
    last_action_dim = mlp["Dense_0"]["kernel"].shape[0] - gru_width
    frames = (window_dim - last_action_dim) // frame_dim - 1
    return RecurrentActor(tuple(widths[:-1]), widths[-1], frames, last_action_dim,
                          gru_width)


class Critic(nn.Module):
    """One Q head: (obs (..., obs_dim), action (..., act_dim)) -> Q (...)."""

    hidden: Sequence[int]
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        return MLP(self.hidden, 1, self.matmul_dtype)(x)[..., 0]


TwinCritic = nn.vmap(
    Critic,
    variable_axes={"params": 0},
    split_rngs={"params": True},
    in_axes=None,
    out_axes=0,
    axis_size=2,
)
"""Two independent Critic heads with stacked params: returns Q of shape (2, ...)."""


def first_head(twin_params: dict) -> dict:
    """Parameters of Q1 alone, usable with `Critic.apply`."""
    return jax.tree.map(lambda x: x[0], twin_params)
