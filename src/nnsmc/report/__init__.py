"""Outputs of runs: figures, claims, the reproduction report, video and pictures."""
