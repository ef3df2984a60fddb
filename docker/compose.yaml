# landmark-registry with Docker Compose.
#
#   docker compose -f docker/compose.yaml build
#   # first run only: create an admin API key (printed once). Without a key
#   # the server refuses to listen on 0.0.0.0 and the container keeps
#   # restarting.
#   docker compose -f docker/compose.yaml run --rm registry \
#       keys create --db /data/landmarks.db --role admin --name bootstrap
#   docker compose -f docker/compose.yaml up -d
#
# REST on http://127.0.0.1:8080, gRPC on 127.0.0.1:50051. The ports are
# published on the loopback interface only; set LANDMARK_PUBLISH_ADDR=0.0.0.0
# (in the shell or a .env file next to this file) to expose them on every
# interface, preferably with TLS enabled below.

services:
  registry:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: landmark-registry:local
    restart: unless-stopped
    # `docker compose stop/down` sends SIGTERM; the server drains in-flight
    # requests and checkpoints SQLite (WAL) before exiting. Allow it the time.
    stop_grace_period: 30s
    ports:
      - "${LANDMARK_PUBLISH_ADDR:-127.0.0.1}:8080:8080"
      - "${LANDMARK_PUBLISH_ADDR:-127.0.0.1}:50051:50051"
    volumes:
      - landmark-data:/data
      # TLS (optional): put server.pem, server.key and, for client-certificate
      # authentication, ca.pem into docker/certs/, readable by uid 10001, then
      # uncomment this mount and the three LANDMARK_TLS_* variables below.
      # - ./certs:/certs:ro
    environment:
      RUST_LOG: info
      LANDMARK_LOG_FORMAT: json
      # LANDMARK_DB, LANDMARK_HTTP and LANDMARK_GRPC are set in the image
      # (/data/landmarks.db, 0.0.0.0:8080, 0.0.0.0:50051).
      # LANDMARK_TLS_CERT: /certs/server.pem
      # LANDMARK_TLS_KEY: /certs/server.key
      # LANDMARK_TLS_CLIENT_CA: /certs/ca.pem
    # With TLS on, both ports speak TLS only, so point the health check at
    # https (the certificate must name localhost: `landmark-registry certs
    # --host localhost --host <your host> --client healthcheck`); with
    # LANDMARK_TLS_CLIENT_CA it also needs a client certificate:
    # healthcheck:
    #   test: ["CMD", "landmark-registry", "healthcheck",
    #          "--url", "https://localhost:8080/healthz", "--ca", "/certs/ca.pem",
    #          "--client-cert", "/certs/healthcheck.pem",
    #          "--client-key", "/certs/healthcheck.key"]
    # The service needs no Linux capabilities (it binds ports above 1024).
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true

volumes:
  landmark-data:
