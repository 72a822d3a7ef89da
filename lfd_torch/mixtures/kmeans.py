"""Batched k-means++ seeding and Lloyd iterations, used to initialise EM."""

from __future__ import annotations

import torch


def kmeans_plus_plus(x: torch.Tensor, n_clusters: int, generator: torch.Generator) -> torch.Tensor:
    """k-means++ seeding (Arthur & Vassilvitskii 2007) for B independent problems at once.

    :param x: (B, N, F) points; each batch member is seeded independently.
    :param n_clusters: K.
    :param generator: a seeded CPU generator (draws are reproducible for a given seed).
    :return: (B, K, F) initial centres.
    """
    b, n, _ = x.shape
    probs = torch.full((b, n), 1.0 / n, dtype=torch.float64)
    first = torch.multinomial(probs, 1, generator=generator).squeeze(-1).to(x.device)
    centres = [x[torch.arange(b, device=x.device), first]]
    closest = ((x - centres[0].unsqueeze(1)) ** 2).sum(-1)  # (B, N)
    for _ in range(1, n_clusters):
        weights = closest.to(torch.float64).cpu()
        # All points coincide with chosen centres: fall back to uniform draws.
        weights = torch.where(weights.sum(-1, keepdim=True) > 0, weights, torch.ones_like(weights))
        idx = torch.multinomial(weights, 1, generator=generator).squeeze(-1).to(x.device)
        c = x[torch.arange(b, device=x.device), idx]
        centres.append(c)
        closest = torch.minimum(closest, ((x - c.unsqueeze(1)) ** 2).sum(-1))
    return torch.stack(centres, dim=1)


def kmeans_labels(
    x: torch.Tensor,
    n_clusters: int,
    generator: torch.Generator,
    active: torch.Tensor | None = None,
    n_iter: int = 10,
) -> torch.Tensor:
    """Cluster labels from k-means++ seeding followed by batched Lloyd iterations.

    :param x: (B, N, F) points.
    :param n_clusters: K (the largest K in the batch).
    :param generator: seeded generator.
    :param active: (B, K) bool, which centres each member uses (BIC sweeps pad smaller K); None = all.
    :param n_iter: maximum Lloyd iterations (stops early when no label changes).
    :return: (B, N) integer labels in [0, K) restricted to active centres.
    """
    b, n, f = x.shape
    centres = kmeans_plus_plus(x, n_clusters, generator)
    if active is None:
        active = torch.ones(b, n_clusters, dtype=torch.bool, device=x.device)
    inactive_penalty = torch.where(active, 0.0, float("inf")).to(x.dtype).unsqueeze(1)  # (B, 1, K)
    labels = None
    x_sq = (x * x).sum(-1, keepdim=True)  # (B, N, 1)
    for _ in range(n_iter):
        d2 = x_sq - 2.0 * x @ centres.transpose(1, 2) + (centres * centres).sum(-1).unsqueeze(1)
        new_labels = (d2 + inactive_penalty).argmin(-1)
        if labels is not None and bool((new_labels == labels).all()):
            break
        labels = new_labels
        counts = torch.zeros(b, n_clusters, dtype=x.dtype, device=x.device).scatter_add_(
            1, labels, torch.ones_like(labels, dtype=x.dtype)
        )
        sums = torch.zeros(b, n_clusters, f, dtype=x.dtype, device=x.device).scatter_add_(
            1, labels.unsqueeze(-1).expand(b, n, f), x
        )
        centres = torch.where(counts.unsqueeze(-1) > 0, sums / counts.clamp_min(1).unsqueeze(-1), centres)
    assert labels is not None
    return labels
