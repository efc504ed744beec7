from vservo.cli.app import app

app()
