"""ASGI entry point: ``uvicorn service.asgi:app`` (settings from the environment)."""

from .app import create_app

app = create_app()
