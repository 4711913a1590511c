"""The HTTP API: routes, their dependencies, request and response bodies, errors, headers and
security."""
