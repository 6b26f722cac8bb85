"""corridor.service."""
