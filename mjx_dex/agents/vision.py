"""Image observations for any agent: each network reads a vector observation and, through
its own convolutional encoder (``models.networks.ImageEncoder``), an image.

An agent config with ``image_obs_key`` set (e.g. ``"depth"`` of ``prosthetic_grasp``'s
``state_depth`` observation) wraps every network that reads observations (policy,
value or Q networks) in ``models.networks.WithImage``: the network's vector input
``obs[KEY_obs_key]`` gets the image's embedding appended. Each network has its own
encoder, trained by that network's loss (the policy's by the policy loss, the critic's
by the critic loss), as in DrQ and Brax's vision PPO. The image passes through the
agent's running observation normalisation like every other observation (per pixel).
"""

import dataclasses

import flax.linen as nn

from mjx_dex.config import check
from mjx_dex.models.networks import ImageEncoder, WithImage


@dataclasses.dataclass(frozen=True)
class ImageEncoderConfig:
    """The convolutional encoder every network of an agent puts in front of its MLP."""

    features: tuple[int, ...] = (16, 32)
    """Channels of the 3 x 3, stride-2 convolutions."""
    embedding_size: int = 64
    """Size of the image embedding appended to the vector observation."""

    def __post_init__(self):
        check(len(self.features) >= 1 and all(f >= 1 for f in self.features), "image_encoder.features", "needs sizes >= 1")
        check(self.embedding_size >= 1, "image_encoder.embedding_size", f"must be >= 1, got {self.embedding_size}")


def wrap(network: nn.Module, image_obs_key: str, encoder: ImageEncoderConfig) -> nn.Module:
    """``network`` behind its own image encoder if ``image_obs_key`` is set, else unchanged."""
    if not image_obs_key:
        return network
    return WithImage(network, ImageEncoder(encoder.features, encoder.embedding_size))


def network_input(features: dict, vector_key: str, image_obs_key: str):
    """What a (wrapped) network reads of the normalised observations ``features``."""
    if not image_obs_key:
        return features[vector_key]
    return {"vector": features[vector_key], "image": features[image_obs_key]}


def check_image_key(image_obs_key: str, sizes: dict) -> None:
    """Refuses an image key the task lacks or whose observation is not an (H, W) image."""
    if image_obs_key:
        check(image_obs_key in sizes, "image_obs_key", f"the task has no observation {image_obs_key!r}; it has {sorted(sizes)}")
        check(len(sizes[image_obs_key]) == 2, "image_obs_key",
              f"obs[{image_obs_key!r}] has shape {sizes[image_obs_key]}, not an (H, W) image")  # fmt: skip
