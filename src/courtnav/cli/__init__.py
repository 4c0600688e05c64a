"""courtnav.cli."""
