from services.image_server.config import build_parser
from services.image_server.service import ImageService
from vservo.runtime import main

raise SystemExit(main(ImageService, build_parser()))
