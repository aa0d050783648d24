"""Pose estimation's decisions: degeneracy, health, relocalisation (and their orchestration)."""
