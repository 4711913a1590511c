"""The SynergyFit service: settings, routes, session runner, task sources, live events, reports.

Depends on `storage` and `personalizer`; neither of them depends on it.
"""
