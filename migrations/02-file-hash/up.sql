-- 02-file-hash: the SHA-256 of each table file's bytes, so that `vspec verify` finds a flipped
-- byte anywhere in a file (also in parts the content id does not cover: padding, statistics,
-- metadata). NULL for files stored before this migration; those are checked by content only.
ALTER TABLE object_tables ADD COLUMN sha256 TEXT;
