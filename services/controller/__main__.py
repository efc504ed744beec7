from services.controller.config import build_parser
from services.controller.service import ControllerService
from vservo.runtime import main

raise SystemExit(main(ControllerService, build_parser()))
