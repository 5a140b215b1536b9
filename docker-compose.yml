# A deployment: PostgreSQL, the pickgrid API + UI, and one robot worker.
#   PICKGRID_ADMIN_TOKEN=... PICKGRID_ROBOT_TOKEN=... docker compose up -d
# Create the robot token once with:
#   docker compose run --rm api pickgrid token create --role robot --name cell-1
# The worker drives a simulated cell by default; for a real cell set WORKER_ROBOT=xarm,
# WORKER_CAMERA=realsense|oak and XARM_IP, and give the container the camera's USB device.
name: pickgrid

services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: pickgrid
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-pickgrid}
      POSTGRES_DB: pickgrid
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U pickgrid -d pickgrid"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  api:
    build: .
    command: ["pickgrid", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      PICKGRID_DATABASE_URL: postgresql+psycopg://pickgrid:${POSTGRES_PASSWORD:-pickgrid}@db:5432/pickgrid
      PICKGRID_DATA_DIR: /data
      PICKGRID_ADMIN_TOKEN: ${PICKGRID_ADMIN_TOKEN:?set PICKGRID_ADMIN_TOKEN}
    volumes:
      - blobs:/data
    ports:
      - "8000:8000"
    depends_on:
      db:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "curl", "-fs", "http://localhost:8000/api/health"]
      interval: 10s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  worker:
    build: .
    command:
      - sh
      - -c
      - >-
        pickgrid worker --server http://api:8000 --token "$$PICKGRID_ROBOT_TOKEN"
        --robot "$${WORKER_ROBOT:-sim}" --camera "$${WORKER_CAMERA:-sim}" --name "$${WORKER_NAME:-cell-1}"
        $${XARM_IP:+--arm-ip $$XARM_IP}
    environment:
      PICKGRID_ROBOT_TOKEN: ${PICKGRID_ROBOT_TOKEN:-}
      WORKER_ROBOT: ${WORKER_ROBOT:-sim}
      WORKER_CAMERA: ${WORKER_CAMERA:-sim}
      XARM_IP: ${XARM_IP:-}
    depends_on:
      api:
        condition: service_healthy
    stop_grace_period: 60s  # the worker finishes its current motion on SIGTERM
    restart: unless-stopped

volumes:
  pgdata:
  blobs:
