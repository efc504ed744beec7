from vservo.cli import app

app()
