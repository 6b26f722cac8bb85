"""Traffic: time-windowed cell reservations so several vehicles' plans never overlap (issue 25)."""
