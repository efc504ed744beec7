"""The operator's command line (``vservo``): on top of everything, imported by nothing."""
