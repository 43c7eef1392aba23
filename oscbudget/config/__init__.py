"""Configuration layer: read a mission profile, validate it, convert it to SI, freeze it."""

from oscbudget.config.profile import Dist, MissionProfile, load_profile, read_profile

__all__ = ["Dist", "MissionProfile", "load_profile", "read_profile"]
