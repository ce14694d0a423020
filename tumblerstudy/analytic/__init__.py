"""Closed forms of the paper (placeholder while being written)."""
