"""courtnav.eval."""
