"""Hydra sweeper ``hydra/sweeper=morti``: morti-lab's optimisers over any app's return value."""
