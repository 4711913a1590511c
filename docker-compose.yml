# The SynergyFit service. Minimal until the service issue lands: the image runs the benchmark.
services:
  synergyfit:
    build: .
    volumes:
      - synergyfit-data:/app/data
volumes:
  synergyfit-data: {}
