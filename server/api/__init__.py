"""HTTP: the app factory, routers, dependencies, security headers and the hand-written key-press routes."""
