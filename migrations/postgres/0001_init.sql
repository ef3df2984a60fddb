-- The registry's schema on PostgreSQL: the same tables, columns and meaning as
-- migrations/sqlite (0001–0005 folded into one), in PostgreSQL's types.
-- Times are Unix milliseconds (UTC); angles degrees; flags 0/1 as on SQLite.
-- Text sorts and compares bytewise (COLLATE "C"), as SQLite's does, so keyset
-- pages and label sorting agree across the two engines.

CREATE TABLE robots (
    id          TEXT COLLATE "C" PRIMARY KEY,
    created_at  BIGINT NOT NULL
);

CREATE TABLE sensors (
    id              TEXT COLLATE "C" PRIMARY KEY,
    robot_id        TEXT COLLATE "C" NOT NULL,
    fx              DOUBLE PRECISION,
    fy              DOUBLE PRECISION,
    cx              DOUBLE PRECISION,
    cy              DOUBLE PRECISION,
    baseline_m      DOUBLE PRECISION,
    doffs           DOUBLE PRECISION,
    width           BIGINT,
    height          BIGINT,
    mount_height_m  DOUBLE PRECISION,
    updated_at      BIGINT NOT NULL,
    near_m          DOUBLE PRECISION,
    far_m           DOUBLE PRECISION,
    registered_at   BIGINT
);
CREATE INDEX sensors_robot ON sensors (robot_id);

CREATE TABLE landmarks (
    id            TEXT COLLATE "C" PRIMARY KEY,
    label         TEXT COLLATE "C" NOT NULL DEFAULT '',
    map_x         DOUBLE PRECISION,
    map_y         DOUBLE PRECISION,
    map_z         DOUBLE PRECISION,
    map_aligned   BIGINT NOT NULL DEFAULT 0,
    version       BIGINT NOT NULL,
    aspect_count  BIGINT NOT NULL,
    scheme        TEXT NOT NULL,
    descriptor    BYTEA NOT NULL,
    created_at    BIGINT NOT NULL,
    updated_at    BIGINT NOT NULL
);
CREATE INDEX landmarks_label ON landmarks (label);
CREATE INDEX landmarks_updated ON landmarks (updated_at);
CREATE INDEX landmarks_updated_id ON landmarks (updated_at, id);
CREATE INDEX landmarks_created_id ON landmarks (created_at, id);
CREATE INDEX landmarks_label_id ON landmarks (lower(label), id);
CREATE INDEX landmarks_aspects_id ON landmarks (aspect_count, id);

CREATE TABLE aspects (
    id              TEXT COLLATE "C" PRIMARY KEY,
    landmark_id     TEXT COLLATE "C" NOT NULL REFERENCES landmarks (id) ON DELETE CASCADE,
    robot_id        TEXT COLLATE "C" NOT NULL,
    sensor_id       TEXT COLLATE "C" NOT NULL,
    pose_x          DOUBLE PRECISION,
    pose_y          DOUBLE PRECISION,
    pose_z          DOUBLE PRECISION,
    pose_yaw_deg    DOUBLE PRECISION,
    pose_qw         DOUBLE PRECISION,
    pose_qx         DOUBLE PRECISION,
    pose_qy         DOUBLE PRECISION,
    pose_qz         DOUBLE PRECISION,
    view_yaw_deg    DOUBLE PRECISION NOT NULL,
    yaw_source      TEXT NOT NULL CHECK (yaw_source IN ('given', 'pose', 'estimated')),
    source          TEXT NOT NULL CHECK (source IN ('frame', 'prebuilt')),
    captured_at     BIGINT NOT NULL,
    points          BIGINT NOT NULL,
    spatiogram      BYTEA NOT NULL,
    observation_id  TEXT COLLATE "C",
    created_at      BIGINT NOT NULL,
    anchored        BIGINT NOT NULL DEFAULT 0
);
CREATE INDEX aspects_landmark ON aspects (landmark_id, id);
CREATE INDEX aspects_robot ON aspects (robot_id);
CREATE INDEX aspects_sensor ON aspects (sensor_id);
CREATE INDEX aspects_captured ON aspects (captured_at);

CREATE TABLE observations (
    robot_id        TEXT COLLATE "C" NOT NULL,
    observation_id  TEXT COLLATE "C" NOT NULL,
    request_hash    BYTEA NOT NULL,
    landmark_id     TEXT COLLATE "C" NOT NULL,
    aspect_id       TEXT COLLATE "C" NOT NULL,
    created         BIGINT NOT NULL,
    view_yaw_deg    DOUBLE PRECISION NOT NULL,
    yaw_source      TEXT NOT NULL,
    similarity      DOUBLE PRECISION,
    points          BIGINT NOT NULL,
    created_at      BIGINT NOT NULL,
    PRIMARY KEY (robot_id, observation_id)
);

-- The change feed, in commit order. Several service processes write here at
-- once, so a plain sequence default would let a later-numbered event commit
-- first and a replica reading "events after N" skip the earlier one for good.
-- The trigger takes a transaction-scoped lock before numbering the event, so
-- numbers are handed out in commit order (writers insert their event last, just
-- before committing, so the lock is held only for the commit), and it announces
-- each event on the `landmark_events` channel, delivered at commit.
CREATE SEQUENCE events_seq;
CREATE TABLE events (
    seq          BIGINT PRIMARY KEY,
    kind         TEXT NOT NULL CHECK (kind IN ('created', 'fused', 'deleted', 'rebuilt')),
    landmark_id  TEXT COLLATE "C" NOT NULL,
    aspect_id    TEXT COLLATE "C",
    version      BIGINT NOT NULL,
    at           BIGINT NOT NULL
);

CREATE FUNCTION events_number() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    -- 'events' as a 64-bit key: one lock for every writer of the feed
    PERFORM pg_advisory_xact_lock(7310582110474125939);
    NEW.seq := nextval('events_seq');
    RETURN NEW;
END
$$;
CREATE TRIGGER events_number BEFORE INSERT ON events
    FOR EACH ROW EXECUTE FUNCTION events_number();

CREATE FUNCTION events_announce() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM pg_notify('landmark_events', NEW.seq::text);
    RETURN NULL;
END
$$;
CREATE TRIGGER events_announce AFTER INSERT ON events
    FOR EACH ROW EXECUTE FUNCTION events_announce();

CREATE TABLE api_keys (
    key_id        TEXT COLLATE "C" PRIMARY KEY,
    name          TEXT NOT NULL,
    role          TEXT NOT NULL CHECK (role IN ('robot', 'viewer', 'admin')),
    robot_id      TEXT COLLATE "C",
    secret_sha256 BYTEA NOT NULL CHECK (length(secret_sha256) = 32),
    created_at    BIGINT NOT NULL,
    expires_at    BIGINT,
    revoked_at    BIGINT,
    CHECK ((role = 'robot') = (robot_id IS NOT NULL))
);

CREATE TABLE index_records (
    landmark_id TEXT COLLATE "C" PRIMARY KEY,
    version BIGINT NOT NULL,
    format BIGINT NOT NULL,
    record BYTEA NOT NULL
);
