-- The registry's schema. Times are Unix milliseconds (UTC); angles degrees.
-- Descriptors and aspect spatiograms are `[format byte] ++ landmark.v1.Spatiogram`.

CREATE TABLE robots (
    id          TEXT PRIMARY KEY,
    created_at  INTEGER NOT NULL
);

-- Sensors with their intrinsics as last seen; frames carry the camera too.
CREATE TABLE sensors (
    id          TEXT PRIMARY KEY,
    robot_id    TEXT NOT NULL,
    fx          REAL,
    fy          REAL,
    cx          REAL,
    cy          REAL,
    baseline_m  REAL,
    doffs       REAL,
    width       INTEGER,
    height      INTEGER,
    -- camera mount on the robot: height of the optical centre above the ground (m)
    mount_height_m REAL,
    updated_at  INTEGER NOT NULL
);
CREATE INDEX sensors_robot ON sensors (robot_id);

CREATE TABLE landmarks (
    id            TEXT PRIMARY KEY,
    label         TEXT NOT NULL DEFAULT '',
    -- position in the map frame, when a frame with a robot pose located it
    map_x         REAL,
    map_y         REAL,
    map_z         REAL,
    -- the landmark frame's axes follow the map's (x_L = x, y_L = z, z_L = −y),
    -- so views with a robot pose get their yaw from geometry
    map_aligned   INTEGER NOT NULL DEFAULT 0,
    version       INTEGER NOT NULL,
    aspect_count  INTEGER NOT NULL,
    scheme        TEXT NOT NULL,
    descriptor    BLOB NOT NULL,
    created_at    INTEGER NOT NULL,
    updated_at    INTEGER NOT NULL
);
CREATE INDEX landmarks_label ON landmarks (label);
CREATE INDEX landmarks_updated ON landmarks (updated_at);

CREATE TABLE aspects (
    id              TEXT PRIMARY KEY,
    landmark_id     TEXT NOT NULL REFERENCES landmarks (id) ON DELETE CASCADE,
    robot_id        TEXT NOT NULL,
    sensor_id       TEXT NOT NULL,
    pose_x          REAL,
    pose_y          REAL,
    pose_z          REAL,
    pose_yaw_deg    REAL,
    pose_qw         REAL,
    pose_qx         REAL,
    pose_qy         REAL,
    pose_qz         REAL,
    view_yaw_deg    REAL NOT NULL,
    yaw_source      TEXT NOT NULL CHECK (yaw_source IN ('given', 'pose', 'estimated')),
    source          TEXT NOT NULL CHECK (source IN ('frame', 'prebuilt')),
    captured_at     INTEGER NOT NULL,
    points          INTEGER NOT NULL,
    spatiogram      BLOB NOT NULL,
    observation_id  TEXT,
    created_at      INTEGER NOT NULL
);
CREATE INDEX aspects_landmark ON aspects (landmark_id, id);
CREATE INDEX aspects_robot ON aspects (robot_id);
CREATE INDEX aspects_sensor ON aspects (sensor_id);
CREATE INDEX aspects_captured ON aspects (captured_at);

-- Idempotency: the first result of every (robot, observation id), kept even if the
-- landmark is later deleted, so a late retry cannot resurrect it.
CREATE TABLE observations (
    robot_id        TEXT NOT NULL,
    observation_id  TEXT NOT NULL,
    request_hash    BLOB NOT NULL,
    landmark_id     TEXT NOT NULL,
    aspect_id       TEXT NOT NULL,
    created         INTEGER NOT NULL,
    view_yaw_deg    REAL NOT NULL,
    yaw_source      TEXT NOT NULL,
    similarity      REAL,
    points          INTEGER NOT NULL,
    created_at      INTEGER NOT NULL,
    PRIMARY KEY (robot_id, observation_id)
);

-- The change feed, in commit order.
CREATE TABLE events (
    seq          INTEGER PRIMARY KEY AUTOINCREMENT,
    kind         TEXT NOT NULL CHECK (kind IN ('created', 'fused', 'deleted', 'rebuilt')),
    landmark_id  TEXT NOT NULL,
    aspect_id    TEXT,
    version      INTEGER NOT NULL,
    at           INTEGER NOT NULL
);
