"""What a session looks like outside the dashboard: the 3D scene, the replay, reports, FHIR."""
