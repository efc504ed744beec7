from services.features.config import build_parser
from services.features.service import FeaturesService
from vservo.runtime import main

raise SystemExit(main(FeaturesService, build_parser()))
