from services.head_driver.config import build_parser
from services.head_driver.service import HeadService
from vservo.runtime import main

raise SystemExit(main(HeadService, build_parser()))
