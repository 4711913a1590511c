"""Local servers for tests, the load test and the demo: a real `synergyfit serve`, a throw-away
PostgreSQL, the demo patient."""
