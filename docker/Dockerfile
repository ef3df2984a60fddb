# syntax=docker/dockerfile:1
#
# landmark-registry container image. Build from the repository root:
#
#   docker build -f docker/Dockerfile -t landmark-registry .
#   # or: docker compose -f docker/compose.yaml build
#
# The image runs `landmark-registry serve` as the non-root user `landmark`
# (uid 10001) with the SQLite database in the /data volume.
#
# First run: the server refuses to listen on a non-loopback address (it binds
# 0.0.0.0 in here) unless API keys exist, so create an admin key first. It is
# printed once; store it somewhere safe:
#
#   docker compose -f docker/compose.yaml run --rm registry \
#       keys create --db /data/landmarks.db --role admin --name bootstrap
#
# (from the docker/ directory: `docker compose run --rm registry keys create ...`)

############################ builder ############################
FROM rust:1.94-bookworm AS builder

WORKDIR /app

# Everything cargo needs to parse the manifest and build the binary. build.rs
# compiles proto/ with protox (pure Rust, no protoc); migrations/ is embedded
# by sqlx::migrate!. Cargo.toml declares [[bench]] and [[test]] targets and
# auto-discovers examples/, so those files must be present for the manifest
# to load even though only the binary is built.
COPY Cargo.toml Cargo.lock build.rs ./
COPY proto ./proto
COPY migrations ./migrations
# The tuned config is compiled into the demo (include_str!) and shipped below.
COPY docker/landmark-registry.toml ./docker/landmark-registry.toml
COPY src ./src
COPY benches ./benches
COPY examples ./examples
COPY tests ./tests

# The registry cache keeps downloaded crates across builds, the target cache
# keeps compiled dependencies. target/ lives only in the cache mount, so the
# binary is copied out of it within the same RUN.
RUN --mount=type=cache,target=/usr/local/cargo/registry,sharing=locked \
    --mount=type=cache,target=/app/target,sharing=locked \
    cargo build --release --locked --bin landmark-registry \
 && install -D -m 0755 target/release/landmark-registry /out/landmark-registry

############################ runtime ############################
FROM debian:bookworm-slim AS runtime

# ca-certificates only (SQLite is bundled into the binary; it links nothing
# beyond glibc and libgcc, both part of the base image).
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates \
 && rm -rf /var/lib/apt/lists/*

RUN groupadd --system --gid 10001 landmark \
 && useradd --system --uid 10001 --gid landmark --home-dir /data \
        --no-create-home --shell /usr/sbin/nologin landmark \
 && mkdir -p /data \
 && chown landmark:landmark /data

COPY --from=builder /out/landmark-registry /usr/local/bin/landmark-registry
# The tuned recognition recipe, ready for `serve --config /etc/landmark-registry/tuned.toml`.
COPY docker/landmark-registry.toml /etc/landmark-registry/tuned.toml

# Ownership is set above, before the VOLUME line: changes made to a volume
# path after it is declared are discarded. A fresh named volume copies this
# directory's ownership, so the database is writable by uid 10001.
VOLUME ["/data"]
WORKDIR /data

ENV LANDMARK_DB=/data/landmarks.db \
    LANDMARK_HTTP=0.0.0.0:8080 \
    LANDMARK_GRPC=0.0.0.0:50051

EXPOSE 8080 50051

# Numeric uid:gid so orchestrators can verify runAsNonRoot.
USER 10001:10001

# The binary checks itself: `healthcheck` GETs the URL and exits 0 on 200,
# non-zero otherwise, so the image needs no curl. If LANDMARK_HTTP is changed
# to another port, override this HEALTHCHECK too.
HEALTHCHECK --interval=30s --timeout=5s --start-period=15s --retries=3 \
    CMD ["landmark-registry", "healthcheck", "--url", "http://127.0.0.1:8080/healthz"]

# SIGTERM (docker stop) makes `serve` finish in-flight requests and checkpoint
# SQLite before exiting; give it time (compose sets stop_grace_period: 30s).
STOPSIGNAL SIGTERM

ENTRYPOINT ["landmark-registry"]
CMD ["serve"]
