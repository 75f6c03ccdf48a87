"""Actor and critic networks (flax.linen)."""

from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "swish": nn.swish,
    "tanh": nn.tanh,
    "relu": nn.relu,
    "elu": nn.elu,
}


class MLP(nn.Module):
    """Dense layers with an activation between them; the last layer is linear."""

    hidden_sizes: Sequence[int]
    output_size: int
    activation: str = "swish"
    output_scale: float = 1.0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        for size in self.hidden_sizes:
            x = act(nn.Dense(size, kernel_init=nn.initializers.orthogonal(jnp.sqrt(2.0)))(x))
        return nn.Dense(self.output_size, kernel_init=nn.initializers.orthogonal(self.output_scale))(x)


class GaussianPolicy(nn.Module):
    """Mean of a diagonal Gaussian over pre-tanh actions, with a state-independent log std."""

    hidden_sizes: Sequence[int]
    action_size: int
    activation: str = "swish"
    init_action_std: float = 0.5

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        mean = MLP(self.hidden_sizes, self.action_size, self.activation, output_scale=0.01)(obs)
        log_std = self.param(
            "log_std", nn.initializers.constant(jnp.log(self.init_action_std)), (self.action_size,)
        )
        return mean, jnp.broadcast_to(log_std, mean.shape)


class ValueHeads(nn.Module):
    """One value per named head on a shared torso: output (..., len(head_names))."""

    hidden_sizes: Sequence[int]
    head_names: Sequence[str]
    activation: str = "swish"

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return MLP(self.hidden_sizes, len(self.head_names), self.activation)(obs)


class SeparateValueHeads(nn.Module):
    """One value per named head, each on its own torso: output (..., len(head_names))."""

    hidden_sizes: Sequence[int]
    head_names: Sequence[str]
    activation: str = "swish"

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return jnp.concatenate(
            [MLP(self.hidden_sizes, 1, self.activation, name=f"head_{name}")(obs) for name in self.head_names], axis=-1
        )


class GaussianDynamics(nn.Module):
    """f(s, a): a diagonal Gaussian over the next-state change (tams2018inhand eqs. 3-4).

    Returns the mean and log standard deviation (clipped to [-5, 2]) of s' - s.
    """

    hidden_sizes: Sequence[int]
    state_size: int
    activation: str = "swish"

    @nn.compact
    def __call__(self, state: jax.Array, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        out = MLP(self.hidden_sizes, 2 * self.state_size, self.activation)(jnp.concatenate([state, action], axis=-1))
        mean, log_std = jnp.split(out, 2, axis=-1)
        return mean, jnp.clip(log_std, -5.0, 2.0)


class TanhGaussianPolicy(nn.Module):
    """SAC's actor: mean and log std of a diagonal Gaussian over pre-tanh actions, both state-dependent.

    The log std is squashed smoothly into [min_log_std, max_log_std]; the last layer
    starts small (scale 0.01), so the initial mean is near 0 and the log std near the
    middle of its range.
    """

    hidden_sizes: Sequence[int]
    action_size: int
    activation: str = "relu"
    min_log_std: float = -5.0
    max_log_std: float = 2.0

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        out = MLP(self.hidden_sizes, 2 * self.action_size, self.activation, output_scale=0.01)(obs)
        mean, raw_log_std = jnp.split(out, 2, axis=-1)
        log_std = self.min_log_std + 0.5 * (self.max_log_std - self.min_log_std) * (jnp.tanh(raw_log_std) + 1.0)
        return mean, log_std


class QEnsemble(nn.Module):
    """``num_critics`` independent state-action values Q_i(obs, action): output (..., num_critics)."""

    hidden_sizes: Sequence[int]
    num_critics: int = 2
    activation: str = "relu"

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        return jnp.concatenate(
            [MLP(self.hidden_sizes, 1, self.activation, name=f"q_{i}")(x) for i in range(self.num_critics)], axis=-1
        )


class ImageEncoder(nn.Module):
    """A small convolutional encoder of single-channel images (..., H, W) to an embedding.

    ``features`` 3 x 3 convolutions of stride 2 (padding "SAME"), each followed by the
    activation, then a linear layer to ``embedding_size`` and a LayerNorm (keeps the
    embedding's scale that of a normalised vector observation)."""

    features: Sequence[int] = (16, 32)
    embedding_size: int = 64
    activation: str = "relu"

    @nn.compact
    def __call__(self, image: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        batch_shape, (height, width) = image.shape[:-2], image.shape[-2:]
        x = image.reshape((-1, height, width, 1))
        for size in self.features:
            x = act(nn.Conv(size, (3, 3), strides=(2, 2), padding="SAME", kernel_init=nn.initializers.orthogonal(jnp.sqrt(2.0)))(x))
        x = nn.Dense(self.embedding_size, kernel_init=nn.initializers.orthogonal(1.0))(x.reshape((x.shape[0], -1)))
        return nn.LayerNorm()(x).reshape((*batch_shape, self.embedding_size))


class WithImage(nn.Module):
    """``inner`` reading a vector observation with an image's embedding appended.

    Input: ``{"vector": (..., n), "image": (..., H, W)}`` (``mjx_dex.agents.vision``); the
    encoder is this network's own, trained by the loss ``inner``'s output enters."""

    inner: nn.Module
    encoder: ImageEncoder

    @nn.compact
    def __call__(self, obs: dict, *args):
        return self.inner(jnp.concatenate([obs["vector"], self.encoder(obs["image"])], axis=-1), *args)
