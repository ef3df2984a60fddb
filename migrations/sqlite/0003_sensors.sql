-- Sensors as first-class records (registered once, named by frames): the depth
-- range the robot images landmarks at picks the stereo disparity range, and
-- `registered_at` tells a registered sensor from one only seen in provenance.
ALTER TABLE sensors ADD COLUMN near_m REAL;
ALTER TABLE sensors ADD COLUMN far_m REAL;
ALTER TABLE sensors ADD COLUMN registered_at INTEGER;

-- An aspect whose origin is on the landmark's axis (the frame gave
-- params.axis_camera): registration of a landmark's aspects leaves it in place.
ALTER TABLE aspects ADD COLUMN anchored INTEGER NOT NULL DEFAULT 0;
