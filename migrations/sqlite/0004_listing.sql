-- Keyset pages of GET /v1/landmarks under every sort (see store/list.rs): each
-- sort key with the id that breaks its ties, so a page is one index range scan.
CREATE INDEX landmarks_updated_id ON landmarks (updated_at, id);
CREATE INDEX landmarks_created_id ON landmarks (created_at, id);
CREATE INDEX landmarks_label_id ON landmarks (label COLLATE NOCASE, id);
CREATE INDEX landmarks_aspects_id ON landmarks (aspect_count, id);
