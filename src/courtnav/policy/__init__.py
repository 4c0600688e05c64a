"""courtnav.policy."""
