-- Fusion over a fleet's life (issue 27): as migrations/sqlite/0006_fusion.sql.
ALTER TABLE aspects ADD COLUMN offset_x DOUBLE PRECISION NOT NULL DEFAULT 0;
ALTER TABLE aspects ADD COLUMN offset_z DOUBLE PRECISION NOT NULL DEFAULT 0;
ALTER TABLE aspects ADD COLUMN in_entry BIGINT NOT NULL DEFAULT 1;
ALTER TABLE aspects ADD COLUMN yaw_confidence DOUBLE PRECISION;
ALTER TABLE aspects ADD COLUMN checked_entry_aspects BIGINT NOT NULL DEFAULT 0;
-- Why mode auto put the view in its landmark (the decision's reason).
ALTER TABLE aspects ADD COLUMN join_reason TEXT;
CREATE INDEX aspects_landmark_yaw ON aspects (landmark_id, in_entry, view_yaw_deg, id);
CREATE INDEX aspects_landmark_held ON aspects (landmark_id, in_entry, checked_entry_aspects, id);

ALTER TABLE landmarks ADD COLUMN entry_aspects BIGINT NOT NULL DEFAULT 0;
UPDATE landmarks SET entry_aspects = aspect_count;

CREATE TABLE landmark_aliases (
    id          TEXT COLLATE "C" PRIMARY KEY,
    landmark_id TEXT COLLATE "C" NOT NULL,
    merged_at   BIGINT NOT NULL
);
CREATE INDEX landmark_aliases_target ON landmark_aliases (landmark_id);

CREATE TABLE aspect_tombstones (
    id          TEXT COLLATE "C" PRIMARY KEY,
    landmark_id TEXT COLLATE "C" NOT NULL,
    deleted_at  BIGINT NOT NULL
);

ALTER TABLE observations ADD COLUMN in_entry BIGINT NOT NULL DEFAULT 1;
ALTER TABLE observations ADD COLUMN yaw_confidence DOUBLE PRECISION;
