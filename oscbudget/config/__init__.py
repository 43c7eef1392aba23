"""Configuration layer: read a mission profile by its declared keys, validate it, convert it
to SI, freeze it."""

from oscbudget.config.profile import load_profile, read_profile
from oscbudget.config.schema import Dist, MissionProfile

__all__ = ["Dist", "MissionProfile", "load_profile", "read_profile"]
