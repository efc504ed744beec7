"""fakerobot: an arm driver adapter for vservo (the example of docs/drivers.md)."""

from fakerobot.arm import FakeArm, FakeArmOptions

__all__ = ["FakeArm", "FakeArmOptions"]
