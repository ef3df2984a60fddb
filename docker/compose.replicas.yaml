# Two landmark-registry replicas on one PostgreSQL, behind one address.
#
#   docker compose -f docker/compose.replicas.yaml build
#   # first run only: an admin API key in the shared database (printed once;
#   # every replica accepts it, and keys made later on any replica reach the
#   # others within the key reload interval)
#   docker compose -f docker/compose.replicas.yaml run --rm registry-a \
#       keys create --db postgres://landmark:landmark@postgres/landmark --role admin --name bootstrap
#   docker compose -f docker/compose.replicas.yaml up -d
#
# REST on http://127.0.0.1:8080 and gRPC on 127.0.0.1:50051, served by nginx,
# which spreads requests over both replicas (HTTP/1.1 for REST and the SSE feed,
# HTTP/2 for gRPC) and stops sending to one whose port is closed. Each replica
# keeps its own in-memory index and follows the other's writes through the
# database (LISTEN/NOTIFY plus the event log), so a write acknowledged by one
# is seen by queries on the other within about a second at most (BENCHMARKS.md,
# "PostgreSQL and replicas"). Change the database password below (and in the
# URLs) before exposing anything; backups: `pg_dump` on the postgres service.

x-registry: &registry
  image: landmark-registry:local
  restart: unless-stopped
  stop_grace_period: 30s
  depends_on:
    postgres:
      condition: service_healthy
  environment:
    RUST_LOG: info
    LANDMARK_LOG_FORMAT: json
    LANDMARK_DB: postgres://landmark:landmark@postgres/landmark
    # The proxy forwards the client's Host header: names other than IPs and
    # localhost must be allowed, e.g. LANDMARK_ALLOWED_HOSTS: registry.lab.example
  cap_drop:
    - ALL
  security_opt:
    - no-new-privileges:true

services:
  postgres:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: landmark
      POSTGRES_PASSWORD: landmark
      POSTGRES_DB: landmark
    volumes:
      - landmark-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "landmark", "-d", "landmark"]
      interval: 5s
      timeout: 3s
      retries: 10

  registry-a:
    <<: *registry
    build:
      context: ..
      dockerfile: docker/Dockerfile

  registry-b:
    <<: *registry

  proxy:
    image: nginx:1.25
    restart: unless-stopped
    depends_on:
      registry-a:
        condition: service_healthy
      registry-b:
        condition: service_healthy
    ports:
      - "${LANDMARK_PUBLISH_ADDR:-127.0.0.1}:8080:8080"
      - "${LANDMARK_PUBLISH_ADDR:-127.0.0.1}:50051:50051"
    volumes:
      - ./nginx-replicas.conf:/etc/nginx/nginx.conf:ro
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://localhost:8080/healthz"]
      interval: 10s
      timeout: 3s
      retries: 3

volumes:
  landmark-pg:
