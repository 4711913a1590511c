"""The SynergyFit service: settings, routes, the live path of a reach, simulations, events, reports.

Depends on `storage` and `personalizer`; neither of them depends on it.
"""
