from services.arm_driver.config import build_parser
from services.arm_driver.service import ArmService
from vservo.runtime import main

raise SystemExit(main(ArmService, build_parser()))
