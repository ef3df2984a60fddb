-- What the in-memory query index derives from each landmark's descriptor (its
-- stand-in and its screen, `wire::index_record`), so start-up reads it instead of
-- recomputing it. A cache: a row whose version or format does not match is
-- ignored and recomputed; rows of deleted landmarks are pruned at start-up.
CREATE TABLE index_records (
    landmark_id TEXT PRIMARY KEY,
    version INTEGER NOT NULL,
    format INTEGER NOT NULL,
    record BLOB NOT NULL
);
