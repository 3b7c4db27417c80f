"""``python -m mimic.cli``: the ``mimic`` command line."""

from mimic.cli import app

app()
