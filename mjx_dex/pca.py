"""Principal component analysis as pure, jittable functions (ahn2025kinesthetic's F/T encoder).

ahn2025kinesthetic (Section III-C) compresses the 36 stacked force/torque differences to 18
values with PCA before they reach the policy. ``fit`` computes the encoder from
samples (eigen-decomposition of the sample covariance, components ordered by
explained variance, signs fixed so each component's largest entry is positive);
``encode`` projects, ``decode`` maps back. The encoder is a dict of arrays, so it is
stored with the checkpoint like any other parameter and vmaps over seeds.
No whitening: the inputs are already on a common scale (the task clips them to +-1.5).
"""

import jax
import jax.numpy as jnp


def fit(samples: jax.Array, num_components: int) -> dict[str, jax.Array]:
    """PCA of ``samples`` (num_samples, num_features).

    Returns ``mean`` (num_features,), ``components`` (num_features, num_components)
    with orthonormal columns, and ``explained_variance_ratio`` (num_components,).
    """
    num_samples, num_features = samples.shape
    if not 1 <= num_components <= num_features:
        raise ValueError(f"pca.fit: num_components must be in [1, {num_features}], got {num_components}")
    if num_samples < 2:
        raise ValueError(f"pca.fit: needs at least 2 samples, got {num_samples}")
    mean = jnp.mean(samples, axis=0)
    centred = samples - mean
    covariance = centred.T @ centred / (num_samples - 1)
    eigenvalues, eigenvectors = jnp.linalg.eigh(covariance)  # ascending
    order = jnp.argsort(-eigenvalues)[:num_components]
    components = eigenvectors[:, order]
    largest = jnp.take_along_axis(components, jnp.argmax(jnp.abs(components), axis=0)[None], axis=0)
    components = components * jnp.where(largest < 0, -1.0, 1.0)
    variance = jnp.maximum(eigenvalues, 0.0)
    ratio = variance[order] / jnp.maximum(jnp.sum(variance), 1e-12)
    return {"mean": mean, "components": components, "explained_variance_ratio": ratio}


def encode(pca: dict[str, jax.Array], x: jax.Array) -> jax.Array:
    """Coordinates of ``x`` (..., num_features) on the principal components."""
    return (x - pca["mean"]) @ pca["components"]


def decode(pca: dict[str, jax.Array], z: jax.Array) -> jax.Array:
    """The point of feature space with principal coordinates ``z`` (..., num_components)."""
    return z @ pca["components"].T + pca["mean"]
