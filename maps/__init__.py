"""corridor.maps."""
