# pickgrid server and worker image (the same image runs both; docker-compose.yml picks the command).
FROM python:3.11-slim-bookworm
RUN apt-get update && apt-get install -y --no-install-recommends libusb-1.0-0 libgomp1 curl \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md alembic.ini ./
COPY backend ./backend
COPY migrations ./migrations
COPY frontend ./frontend
RUN pip install --no-cache-dir -e '.[hardware]'
ENV PICKGRID_DATA_DIR=/data
VOLUME /data
EXPOSE 8000
CMD ["pickgrid", "serve", "--host", "0.0.0.0", "--port", "8000"]
