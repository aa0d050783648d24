"""Pose estimation's decisions: the tracker, degeneracy, health, relocalisation, the pose graph and
loop closure (docs/architecture.md, "Tracking's decisions")."""
