"""corridor.clients."""
