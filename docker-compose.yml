# The SynergyFit service.
#
#   docker compose up                                         SQLite in the synergyfit-data volume
#   docker compose --profile postgres up postgres synergyfit-postgres     PostgreSQL (multi-clinic)
#   docker compose --profile postgres up       the same, with a second process: synergyfit-postgres-2
#
# http://localhost:8000/ is the dashboard (API under /api, OpenAPI at /docs), :8080 the 3D view;
# the PostgreSQL variant is on :8001 and :8081, so both can run side by side. Its second process
# (:8002, 3D view :8082) serves the same clinics from the same database: a device or dashboard
# may use either, live events cross between them (PostgreSQL LISTEN/NOTIFY), and each
# simulated session is driven by one of them, the other taking over within 5 s if it dies.
# Both share the data volume, hence the key that signs sign-ins. The ports are published on
# the host's loopback only: put a TLS reverse proxy in front (and name it in
# SYNERGYFIT_FORWARDED_ALLOW_IPS) to serve a network. SYNERGYFIT_ADMIN_EMAIL and
# SYNERGYFIT_ADMIN_PASSWORD in the environment or an .env file create the first admin; nothing
# is created or printed without them.

x-synergyfit: &synergyfit
  build: .
  image: synergyfit:0.1.0
  restart: unless-stopped
  healthcheck:
    test:
      - CMD
      - python
      - -c
      - import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)
    interval: 10s
    timeout: 5s
    retries: 5
    start_period: 30s

x-admin: &admin  # no value: passed on from the host's environment (or .env) only when set there
  SYNERGYFIT_ADMIN_EMAIL:
  SYNERGYFIT_ADMIN_PASSWORD:
  SYNERGYFIT_FORWARDED_ALLOW_IPS:

services:
  synergyfit:
    <<: *synergyfit
    ports:
      - "127.0.0.1:8000:8000"
      - "127.0.0.1:8080:8080"
    environment:
      <<: *admin
      SYNERGYFIT_DATABASE_URL: sqlite:////app/data/synergyfit.db
    volumes:
      - synergyfit-data:/app/data

  postgres:
    image: postgres:16
    profiles: [postgres]
    restart: unless-stopped
    environment:
      POSTGRES_USER: synergyfit
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-synergyfit}
      POSTGRES_DB: synergyfit
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "synergyfit", "-d", "synergyfit"]
      interval: 5s
      timeout: 5s
      retries: 10

  synergyfit-postgres:
    <<: *synergyfit
    profiles: [postgres]
    ports:
      - "127.0.0.1:8001:8000"
      - "127.0.0.1:8081:8081"
    environment:
      <<: *admin
      SYNERGYFIT_DATABASE_URL: postgresql://synergyfit:${POSTGRES_PASSWORD:-synergyfit}@postgres:5432/synergyfit
      SYNERGYFIT_VISER_PORT: "8081"  # the 3D view's address names its own port: keep it the same outside
    volumes:
      - synergyfit-postgres-data:/app/data
    depends_on:
      postgres:
        condition: service_healthy

  synergyfit-postgres-2:
    <<: *synergyfit
    profiles: [postgres]
    ports:
      - "127.0.0.1:8002:8000"
      - "127.0.0.1:8082:8082"
    environment:
      <<: *admin
      SYNERGYFIT_DATABASE_URL: postgresql://synergyfit:${POSTGRES_PASSWORD:-synergyfit}@postgres:5432/synergyfit
      SYNERGYFIT_VISER_PORT: "8082"
    volumes:
      - synergyfit-postgres-data:/app/data  # the same signing key as the first process
    depends_on:
      synergyfit-postgres:  # started once the first has made the key and migrated
        condition: service_healthy

volumes:
  synergyfit-data: {}
  synergyfit-postgres-data: {}
  postgres-data: {}
