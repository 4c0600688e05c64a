"""courtnav.data."""
