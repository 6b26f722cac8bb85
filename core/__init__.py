"""corridor.core."""
