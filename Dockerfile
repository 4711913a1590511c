# The SynergyFit service: `docker compose up` (see docker-compose.yml), or
#   docker build -t synergyfit . && docker run -p 8000:8000 -p 8080:8080 -v synergyfit-data:/app/data synergyfit
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    SYNERGYFIT_HOST=0.0.0.0 \
    SYNERGYFIT_PORT=8000 \
    SYNERGYFIT_VISER_PORT=8080 \
    SYNERGYFIT_DATA_DIR=/app/data \
    SYNERGYFIT_DATABASE_URL=sqlite:////app/data/synergyfit.db

WORKDIR /app
COPY pyproject.toml README.md ./
COPY personalizer personalizer
COPY storage storage
COPY backend backend
COPY frontend_static frontend_static
# Editable, so the code runs from /app next to frontend_static/, where backend/app.py looks
# for the dashboard (a plain `pip install .` leaves the dashboard out of site-packages).
RUN pip install --no-cache-dir -e ".[postgres]" \
    && useradd --system --uid 10001 --home-dir /app synergyfit \
    && mkdir -p /app/data && chown synergyfit /app/data
USER synergyfit

# The API, dashboard and /docs; the 3D view (viser). Inside the container the service binds
# 0.0.0.0 (Docker's port mapping reaches nothing else); compose publishes the ports on the
# host's loopback only. The SQLite file and secret key (both 0600) live in /app/data: mount a
# volume there.
EXPOSE 8000 8080
VOLUME /app/data
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=5 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)"]

# The README's run command without `--demo` (no demo clinician, no password printed): the
# first admin comes from SYNERGYFIT_ADMIN_EMAIL and SYNERGYFIT_ADMIN_PASSWORD; the host, ports
# and data folder from the environment above (tests/backend/test_deploy.py checks this).
CMD ["synergyfit", "serve"]
