"""The live path: a reach from its task source through the personalizer's step and one commit to the
dashboards and the 3D scene; the sessions' lifecycle; simulated sessions."""
