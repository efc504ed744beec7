"""Hand-tip detector of Section 4: Hough boundaries, hand axis x end line, NCC template."""

from services.features.handtip.detector import HandTipDetector
from services.features.handtip.params import HandTipParams
from services.features.handtip.template import (
    TemplateError,
    TipTemplate,
    draw_template,
    load_templates,
    save_templates,
)

__all__ = [
    "HandTipDetector",
    "HandTipParams",
    "TemplateError",
    "TipTemplate",
    "draw_template",
    "load_templates",
    "save_templates",
]
