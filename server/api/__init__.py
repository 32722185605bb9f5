"""The web side: FastAPI app, REST routes, the frame websocket, sessions and the GL scheduler (docs/api.md)."""
