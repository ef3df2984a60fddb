-- API keys: the secret is never stored, only its SHA-256 (keys are 256-bit
-- random, so a fast hash is enough; there is nothing to brute-force).
CREATE TABLE api_keys (
    key_id        TEXT PRIMARY KEY,
    name          TEXT NOT NULL,
    role          TEXT NOT NULL CHECK (role IN ('robot', 'viewer', 'admin')),
    -- A robot key may only write provenance of this robot.
    robot_id      TEXT,
    secret_sha256 BLOB NOT NULL CHECK (length(secret_sha256) = 32),
    created_at    INTEGER NOT NULL,
    expires_at    INTEGER,
    revoked_at    INTEGER,
    CHECK ((role = 'robot') = (robot_id IS NOT NULL))
);
