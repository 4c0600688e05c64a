"""courtnav.extract."""
