"""Programs a clinic runs beside the server: the reference device, the LSL bridge, the load test."""
