"""Differential-drive conversion for controllers: twist <-> wheel angular speeds.

The maths lives in ``courtnav.physics.wheelchair`` (control may import physics, not the other
way round, and the simulator needs it too); this module is where control code gets it.
"""

from courtnav.physics.wheelchair import limit_twist, twist_to_wheels, wheels_to_twist

__all__ = ["limit_twist", "twist_to_wheels", "wheels_to_twist"]
