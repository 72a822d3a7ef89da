"""Policies: the interface every method implements (``base``) and the LfD policies built on it."""

from lfd_torch.policies.base import Command, EpisodeFrames, Observation, Plan, Policy

__all__ = ["Command", "EpisodeFrames", "Observation", "Plan", "Policy"]
