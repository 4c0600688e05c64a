"""courtnav.estimate."""
