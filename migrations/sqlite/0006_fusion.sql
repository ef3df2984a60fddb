-- Fusion over a fleet's life (issue 27). How fusion placed each aspect, so an
-- entry is rebuilt from its aspects in the order they came without registering
-- them all again: the registration offset (landmark-frame x, z, metres), whether
-- the aspect is in the fused mixture (0: held out, its estimated yaw ambiguous),
-- the estimate's confidence, and how many aspects the entry held when a held one was last
-- checked. The index on yaw finds an entry's views nearest a new one's, the
-- other the held-out aspects due to be tried again, both without a sort.
ALTER TABLE aspects ADD COLUMN offset_x REAL NOT NULL DEFAULT 0;
ALTER TABLE aspects ADD COLUMN offset_z REAL NOT NULL DEFAULT 0;
ALTER TABLE aspects ADD COLUMN in_entry INTEGER NOT NULL DEFAULT 1;
ALTER TABLE aspects ADD COLUMN yaw_confidence REAL;
ALTER TABLE aspects ADD COLUMN checked_entry_aspects INTEGER NOT NULL DEFAULT 0;
-- Why mode auto put the view in its landmark (the decision's reason).
ALTER TABLE aspects ADD COLUMN join_reason TEXT;
CREATE INDEX aspects_landmark_yaw ON aspects (landmark_id, in_entry, view_yaw_deg, id);
CREATE INDEX aspects_landmark_held ON aspects (landmark_id, in_entry, checked_entry_aspects, id);

-- Aspects in the fused mixture (the rest are held out).
ALTER TABLE landmarks ADD COLUMN entry_aspects INTEGER NOT NULL DEFAULT 0;
UPDATE landmarks SET entry_aspects = aspect_count;

-- A landmark merged into another answers by the other's id: a retried merge is
-- a no-op, and a client holding the old id is told where it went.
CREATE TABLE landmark_aliases (
    id          TEXT PRIMARY KEY,
    landmark_id TEXT NOT NULL,
    merged_at   INTEGER NOT NULL
);
CREATE INDEX landmark_aliases_target ON landmark_aliases (landmark_id);

-- An aspect deleted by an admin leaves its id and landmark: a retried deletion
-- answers as the first did.
CREATE TABLE aspect_tombstones (
    id          TEXT PRIMARY KEY,
    landmark_id TEXT NOT NULL,
    deleted_at  INTEGER NOT NULL
);

-- A retry answers as the first request did, held out or not.
ALTER TABLE observations ADD COLUMN in_entry INTEGER NOT NULL DEFAULT 1;
ALTER TABLE observations ADD COLUMN yaw_confidence REAL;
